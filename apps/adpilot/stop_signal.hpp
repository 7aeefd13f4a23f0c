// Ctrl-C / SIGTERM / SIGHUP / SIGQUIT handling shared by the long-running CLI commands (gps, joy,
// telemetry-demo).
#pragma once

namespace adpilot::cli {

// Clears the stop flag and installs SIGINT / SIGTERM / SIGHUP / SIGQUIT handlers that set it.
// SIGPIPE keeps its default: `adpilot gps | head` ends when head does.
void install_stop_signals();

// True once one of those signals arrived after install_stop_signals(). Async-signal-safe flag.
bool stop_requested();

}  // namespace adpilot::cli
