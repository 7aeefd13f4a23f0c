// Ctrl-C / SIGTERM / SIGHUP / SIGQUIT handling for the CLI.
#include "adpilot/stop_signal.hpp"

#include <atomic>
#include <csignal>
#include <initializer_list>

namespace adpilot::cli {
namespace {

std::atomic<bool> g_stop{false};
static_assert(std::atomic<bool>::is_always_lock_free, "the signal handler needs a lock-free flag");

extern "C" void on_stop_signal(int) {
  g_stop.store(true);
}

}  // namespace

void install_stop_signals() {
  g_stop.store(false);
  for (const int sig : {SIGINT, SIGTERM, SIGHUP, SIGQUIT}) {
    std::signal(sig, on_stop_signal);
  }
}

bool stop_requested() {
  return g_stop.load();
}

}  // namespace adpilot::cli
