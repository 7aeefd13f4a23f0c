// Runs a fuzz harness over files with any compiler, so the regular test suite exercises every
// harness and its committed corpus: <target>_replay FILE|DIR... (directories in name order).
// Fails when an input makes the harness abort, when a path cannot be read, or when no input was
// given at all.
#include <dirent.h>
#include <sys/stat.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace {

bool run_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "fuzz replay: cannot read %s\n", path.c_str());
    return false;
  }
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                        std::istreambuf_iterator<char>());
  std::fprintf(stderr, "fuzz replay: %s (%zu bytes)\n", path.c_str(), bytes.size());
  LLVMFuzzerTestOneInput(bytes.data(), bytes.size());
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  int files = 0;
  for (int i = 1; i < argc; ++i) {
    struct stat st {};
    if (::stat(argv[i], &st) == 0 && S_ISDIR(st.st_mode)) {
      std::vector<std::string> names;
      if (DIR* dir = ::opendir(argv[i])) {
        while (const dirent* e = ::readdir(dir)) {
          if (e->d_name[0] != '.') {
            names.emplace_back(e->d_name);
          }
        }
        ::closedir(dir);
      }
      std::sort(names.begin(), names.end());
      for (const std::string& n : names) {
        if (!run_file(std::string(argv[i]) + "/" + n)) {
          return 1;
        }
        ++files;
      }
    } else {
      if (!run_file(argv[i])) {
        return 1;
      }
      ++files;
    }
  }
  std::printf("fuzz replay: %d inputs passed\n", files);
  return files > 0 ? 0 : 1;
}
