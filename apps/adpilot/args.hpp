// A small command-line parser shared by the adpilot subcommands: --flag, --option VALUE or
// --option=VALUE, positionals, generated --help, --version, and number parsing with one-line
// errors.
#pragma once

#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace adpilot::cli {

// A usage error: main prints "adpilot <command>: error: <what>" and exits with status 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class ArgParser {
 public:
  ArgParser(std::string command, std::string synopsis, std::string description);

  void add_flag(const std::string& name, const std::string& help);
  void add_option(const std::string& name, const std::string& metavar, const std::string& help);
  // An option that may be given several times; read it with values().
  void add_repeatable_option(const std::string& name, const std::string& metavar,
                             const std::string& help);

  // Parses args; returns false when --help/-h or --version was given (the help text or
  // "<program> <version>" has been printed).
  // Throws UsageError for unknown options, missing values or repeated options.
  bool parse(const std::vector<std::string>& args);

  bool has(const std::string& name) const;
  std::optional<std::string> value(const std::string& name) const;
  // Every value of a repeatable option, in command-line order.
  std::vector<std::string> values(const std::string& name) const;
  const std::vector<std::string>& positionals() const { return positionals_; }
  std::string help() const;
  // "<program> <version>\n": the program is the first word of the command name.
  std::string version_line() const;

 private:
  struct Spec {
    std::string name;
    std::string metavar;  // empty for flags
    std::string help;
    bool repeatable = false;
  };
  const Spec* find(const std::string& name) const;

  std::string command_, synopsis_, description_;
  std::vector<Spec> specs_;
  std::vector<std::pair<std::string, std::string>> given_;
  std::vector<std::string> positionals_;
};

// The project's version (CMake's PROJECT_VERSION).
const char* version();

// Strict number parsing: the whole text must be a finite number. `what` names the flag.
double parse_double(const std::string& what, const std::string& text);
long parse_long(const std::string& what, const std::string& text);
// Comma-separated finite numbers, e.g. "0.0047,-0.0447,2.0002,0.0002".
std::vector<double> parse_double_list(const std::string& what, const std::string& text);

}  // namespace adpilot::cli
