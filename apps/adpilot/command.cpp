// The adpilot CLI's command table.
#include "adpilot/command.hpp"

#include <algorithm>
#include <cstring>

namespace adpilot::cli {
namespace {
std::vector<Command>& table() {
  static std::vector<Command> t;
  return t;
}
}  // namespace

const std::vector<Command>& commands() {
  return table();
}

Registration::Registration(const char* name, const char* summary, CommandFn run) {
  auto& t = table();
  t.push_back({name, summary, run});
  std::sort(t.begin(), t.end(),
            [](const Command& a, const Command& b) { return std::strcmp(a.name, b.name) < 0; });
}

}  // namespace adpilot::cli
