// Runs the fuzz target's checks over files (the committed seed corpus) with any compiler, so the
// regular test suite exercises the harness and its corpus too: marvelmind_fuzz_replay FILE|DIR...
#include <dirent.h>
#include <sys/stat.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

namespace {

int run_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    std::fprintf(stderr, "marvelmind_fuzz_replay: cannot read %s\n", path.c_str());
    return 1;
  }
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)),
                                        std::istreambuf_iterator<char>());
  LLVMFuzzerTestOneInput(bytes.data(), bytes.size());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  int files = 0;
  for (int i = 1; i < argc; ++i) {
    struct stat st {};
    if (::stat(argv[i], &st) == 0 && S_ISDIR(st.st_mode)) {
      DIR* dir = ::opendir(argv[i]);
      while (dirent* e = dir != nullptr ? ::readdir(dir) : nullptr) {
        if (e->d_name[0] != '.') {
          if (run_file(std::string(argv[i]) + "/" + e->d_name) != 0) {
            return 1;
          }
          ++files;
        }
      }
      if (dir != nullptr) {
        ::closedir(dir);
      }
    } else {
      if (run_file(argv[i]) != 0) {
        return 1;
      }
      ++files;
    }
  }
  std::printf("marvelmind_fuzz_replay: %d inputs passed\n", files);
  return files > 0 ? 0 : 1;
}
