// adpilot learn --raw: the gain from one raw learning window (cmd_learn_raw.cpp).
#pragma once

#include <string>
#include <vector>

namespace adpilot::cli {

// True when `args` select the raw-window path (a "--raw" or "--raw=..." argument).
bool is_learn_raw(const std::vector<std::string>& args);

// The --help paragraph and option lines of the raw-window path, for `adpilot learn --help`.
const char* learn_raw_help();

// Runs `adpilot learn --raw FILE.csv --config CONFIG [...]`; returns the exit status (0 accepted,
// 1 refused or unreadable input). Throws UsageError for bad options.
int run_learn_raw(const std::vector<std::string>& args);

}  // namespace adpilot::cli
