// Command-line parsing for the adpilot subcommands.
#include "adpilot/args.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <sstream>

namespace adpilot::cli {

ArgParser::ArgParser(std::string command, std::string synopsis, std::string description)
    : command_(std::move(command)),
      synopsis_(std::move(synopsis)),
      description_(std::move(description)) {}

void ArgParser::add_flag(const std::string& name, const std::string& help) {
  specs_.push_back({name, "", help});
}

void ArgParser::add_option(const std::string& name, const std::string& metavar,
                           const std::string& help) {
  specs_.push_back({name, metavar, help});
}

void ArgParser::add_repeatable_option(const std::string& name, const std::string& metavar,
                                      const std::string& help) {
  specs_.push_back({name, metavar, help, true});
}

const ArgParser::Spec* ArgParser::find(const std::string& name) const {
  for (const Spec& s : specs_) {
    if (s.name == name) {
      return &s;
    }
  }
  return nullptr;
}

bool ArgParser::parse(const std::vector<std::string>& args) {
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (arg == "--help" || arg == "-h") {
      std::cout << help();
      return false;
    }
    if (arg == "--version") {
      std::cout << version_line();
      return false;
    }
    if (arg.size() > 2 && arg.compare(0, 2, "--") == 0) {
      std::string name = arg;
      std::optional<std::string> inline_value;
      const auto eq = arg.find('=');
      if (eq != std::string::npos) {
        name = arg.substr(0, eq);
        inline_value = arg.substr(eq + 1);
      }
      const Spec* spec = find(name);
      if (spec == nullptr) {
        throw UsageError("unknown option '" + name + "' (see " + command_ + " --help)");
      }
      if (!spec->repeatable && has(name)) {
        throw UsageError(name + " given twice");
      }
      if (spec->metavar.empty()) {
        if (inline_value) {
          throw UsageError(name + " takes no value");
        }
        given_.emplace_back(name, "");
      } else if (inline_value) {
        given_.emplace_back(name, *inline_value);
      } else {
        if (i + 1 >= args.size()) {
          throw UsageError(name + " needs a value " + spec->metavar);
        }
        given_.emplace_back(name, args[++i]);
      }
    } else if (arg.size() > 1 && arg[0] == '-' &&
               !std::isdigit(static_cast<unsigned char>(arg[1]))) {
      throw UsageError("unknown option '" + arg + "' (see " + command_ + " --help)");
    } else {
      positionals_.push_back(arg);
    }
  }
  return true;
}

bool ArgParser::has(const std::string& name) const {
  for (const auto& g : given_) {
    if (g.first == name) {
      return true;
    }
  }
  return false;
}

std::optional<std::string> ArgParser::value(const std::string& name) const {
  for (const auto& g : given_) {
    if (g.first == name) {
      return g.second;
    }
  }
  return std::nullopt;
}

std::vector<std::string> ArgParser::values(const std::string& name) const {
  std::vector<std::string> out;
  for (const auto& g : given_) {
    if (g.first == name) {
      out.push_back(g.second);
    }
  }
  return out;
}

std::string ArgParser::help() const {
  std::ostringstream s;
  s << "usage: " << command_ << " " << synopsis_ << "\n\n" << description_ << "\n\noptions:\n";
  for (const Spec& spec : specs_) {
    std::string left = "  " + spec.name + (spec.metavar.empty() ? "" : " " + spec.metavar);
    if (left.size() < 28) {
      left.resize(28, ' ');
    } else {
      left += "\n" + std::string(28, ' ');
    }
    s << left << spec.help << "\n";
  }
  s << "  --help, -h                show this help\n";
  s << "  --version                 show the version\n";
  return s.str();
}

std::string ArgParser::version_line() const {
  return command_.substr(0, command_.find(' ')) + " " + version() + "\n";
}

const char* version() {
  return ADPILOT_VERSION;
}

double parse_double(const std::string& what, const std::string& text) {
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || end != text.c_str() + text.size() || errno == ERANGE || !std::isfinite(v)) {
    throw UsageError(what + ": '" + text + "' is not a finite number");
  }
  return v;
}

long parse_long(const std::string& what, const std::string& text) {
  errno = 0;
  char* end = nullptr;
  const long v = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || end != text.c_str() + text.size() || errno == ERANGE) {
    throw UsageError(what + ": '" + text + "' is not an integer");
  }
  return v;
}

std::vector<double> parse_double_list(const std::string& what, const std::string& text) {
  std::vector<double> out;
  std::size_t start = 0;
  while (true) {
    const auto comma = text.find(',', start);
    const std::string item =
        text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    out.push_back(parse_double(what + " item " + std::to_string(out.size() + 1), item));
    if (comma == std::string::npos) {
      break;
    }
    start = comma + 1;
  }
  return out;
}

}  // namespace adpilot::cli
