// libFuzzer target: the daemon's configuration loader (load_daemon_config: yaml-cpp, then
// YamlReader's tree checks, then every section's typed and range-checked keys) on the input as
// a file. Properties, besides ASan/UBSan:
//  - the loader returns a configuration or throws ConfigError, nothing else (a YAML::Exception,
//    std::invalid_argument or std::out_of_range escaping is a defect: adpilotd reports only
//    ConfigError as "bad configuration");
//  - a ConfigError names the file first ("FILE: ..." or "FILE:LINE: ...");
//  - a configuration that loads is usable: describe() (--check-config) works and the gain
//    store accepts its speed bins and K0, as the daemon builds them at start.
// The input goes through a real file (one per process, rewritten each run) because the loader
// reads a path, as adpilotd does.
#include <fcntl.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <typeinfo>
#include <vector>

#include "adpilot/runtime/config_error.hpp"
#include "adpilot/runtime/daemon_config.hpp"
#include "adpilot/runtime/gain_store.hpp"
#include "fuzz_support.hpp"

namespace {

const std::string& input_path() {
  static const std::string path = [] {
    const char* base = std::getenv("TMPDIR");
    std::string dir =
        std::string(base != nullptr && *base != '\0' ? base : "/tmp") + "/adpilot-yaml-fuzz-XXXXXX";
    ADPILOT_FUZZ_REQUIRE(::mkdtemp(&dir[0]) != nullptr);
    const std::string file = dir + "/config.yaml";
    // Removed at exit; a killed fuzzer leaves one small directory in TMPDIR.
    static std::string cleanup_dir;
    static std::string cleanup_file;
    cleanup_dir = dir;
    cleanup_file = file;
    std::atexit([] {
      ::unlink(cleanup_file.c_str());
      ::rmdir(cleanup_dir.c_str());
    });
    return file;
  }();
  return path;
}

void write_input(const std::uint8_t* data, std::size_t size) {
  const int fd = ::open(input_path().c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  ADPILOT_FUZZ_REQUIRE(fd >= 0);
  std::size_t done = 0;
  while (done < size) {
    const ssize_t n = ::write(fd, data + done, size - done);
    ADPILOT_FUZZ_REQUIRE(n > 0);
    done += static_cast<std::size_t>(n);
  }
  ADPILOT_FUZZ_REQUIRE(::close(fd) == 0);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  write_input(data, size);
  const std::string& path = input_path();
  adpilot::runtime::DaemonConfig config;
  try {
    config = adpilot::runtime::load_daemon_config(path);
  } catch (const adpilot::runtime::ConfigError& e) {
    const std::string what = e.what();
    ADPILOT_FUZZ_REQUIRE(what.rfind(path + ":", 0) == 0);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "load_daemon_config threw a %s, not a ConfigError: %s\n", typeid(e).name(),
                 e.what());
    adpilot::fuzz::fuzz_fail("only ConfigError may escape the loader");
  }
  try {
    const std::string text = adpilot::runtime::describe(config);
    ADPILOT_FUZZ_REQUIRE(!text.empty());
    const adpilot::runtime::GainStore store(adpilot::runtime::active_gains_path(config),
                                            config.control.speed_bin_edges_mps,
                                            std::vector<double>(4, 0.0));
    ADPILOT_FUZZ_REQUIRE(store.bin_count() + 1 == config.control.speed_bin_edges_mps.size());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "a loaded configuration is not usable: %s\n", e.what());
    adpilot::fuzz::fuzz_fail("describe() and GainStore accept every loaded configuration");
  }
  return 0;
}
