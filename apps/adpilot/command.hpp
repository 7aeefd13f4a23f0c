// The adpilot CLI's command table: each apps/adpilot/cmd_<name>.cpp defines one subcommand and
// registers it with a file-scope `const adpilot::cli::Registration` object.
#pragma once

#include <string>
#include <vector>

namespace adpilot::cli {

// A subcommand: receives its arguments after the subcommand name; returns the process exit code
// (0 ok, 1 runtime failure, 2 usage error).
using CommandFn = int (*)(const std::vector<std::string>& args);

struct Command {
  const char* name;
  const char* summary;  // one line for `adpilot --help`
  CommandFn run;
};

const std::vector<Command>& commands();

struct Registration {
  Registration(const char* name, const char* summary, CommandFn run);
};

}  // namespace adpilot::cli
