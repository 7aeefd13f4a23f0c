// adpilot: the command-line tool (offline learning, the simulator, bench tools for the hardware).
#include <algorithm>
#include <exception>
#include <iostream>
#include <string>
#include <vector>

#include "adpilot/args.hpp"
#include "adpilot/command.hpp"

namespace {

void print_help() {
  std::cout << "usage: adpilot <command> [options]   (adpilot <command> --help for details)\n"
               "       adpilot --version\n\n"
               "Data-driven lane-change and car-following control for a scaled car.\n\n"
               "commands:\n";
  for (const auto& c : adpilot::cli::commands()) {
    std::string name = c.name;
    name.resize(std::max<std::size_t>(name.size() + 2, 16), ' ');
    std::cout << "  " << name << c.summary << "\n";
  }
}

}  // namespace

int main(int argc, char* argv[]) {
  if (argc < 2) {
    print_help();
    return 2;
  }
  const std::string name = argv[1];
  if (name == "--help" || name == "-h" || name == "help") {
    print_help();
    return 0;
  }
  if (name == "--version") {
    std::cout << "adpilot " << adpilot::cli::version() << "\n";
    return 0;
  }
  for (const auto& c : adpilot::cli::commands()) {
    if (name == c.name) {
      const std::vector<std::string> args(argv + 2, argv + argc);
      try {
        return c.run(args);
      } catch (const adpilot::cli::UsageError& e) {
        std::cerr << "adpilot " << name << ": error: " << e.what() << "\n";
        return 2;
      } catch (const std::exception& e) {
        std::cerr << "adpilot " << name << ": error: " << e.what() << "\n";
        return 1;
      }
    }
  }
  std::cerr << "adpilot: unknown command '" << name << "' (see adpilot --help)\n";
  return 2;
}
