// Ctrl-C / SIGTERM handling shared by the long-running CLI commands (gps, joy, telemetry-demo).
#pragma once

namespace adpilot::cli {

// Clears the stop flag and installs SIGINT / SIGTERM handlers that set it.
void install_stop_signals();

// True once SIGINT or SIGTERM arrived after install_stop_signals(). Async-signal-safe flag.
bool stop_requested();

}  // namespace adpilot::cli
