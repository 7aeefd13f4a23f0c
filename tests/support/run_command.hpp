// Runs a shell command line for the end-to-end CLI tests and collects what it prints and its
// exit status (128 + signal number when a signal ended it).
#pragma once

#include <sys/wait.h>

#include <catch2/catch.hpp>
#include <cstdio>
#include <string>

namespace adpilot::test {

struct CommandOutput {
  int status = -1;
  std::string out;
};

// `command` goes to /bin/sh as is: append " 2>&1" to collect stderr too.
inline CommandOutput run_command(const std::string& command) {
  CommandOutput o;
  FILE* p = popen(command.c_str(), "r");
  REQUIRE(p != nullptr);
  char buf[4096];
  std::size_t n = 0;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) {
    o.out.append(buf, n);
  }
  const int raw = pclose(p);
  o.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
  return o;
}

}  // namespace adpilot::test
