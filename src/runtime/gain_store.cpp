// Speed-scheduled gain table with versioned, checksummed, atomically replaced persistence.
#include "adpilot/runtime/gain_store.hpp"

#include <dirent.h>
#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "bounded_read.hpp"

namespace adpilot::runtime {

namespace {

std::string errno_text(int e) {
  return std::string(std::strerror(e)) + " (errno " + std::to_string(e) + ")";
}

std::string directory_of(const std::string& path) {
  const std::size_t slash = path.rfind('/');
  if (slash == std::string::npos) {
    return ".";
  }
  return slash == 0 ? "/" : path.substr(0, slash);
}

std::string base_of(const std::string& path) {
  const std::size_t slash = path.rfind('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

// The suffix write_file_atomically() appends; mkstemp(3) replaces the six X by characters of
// [A-Za-z0-9] (glibc's tempname.c alphabet).
constexpr const char* kTempInfix = ".tmp.";

constexpr const char* kTempSuffix = ".tmp.XXXXXX";

constexpr std::size_t kTempRandomChars = 6;

bool is_temp_name_of(const std::string& name, const std::string& base) {
  const std::string prefix = base + kTempInfix;
  if (name.size() != prefix.size() + kTempRandomChars ||
      name.compare(0, prefix.size(), prefix) != 0) {
    return false;
  }
  return std::all_of(name.begin() + static_cast<std::ptrdiff_t>(prefix.size()), name.end(),
                     [](char c) { return std::isalnum(static_cast<unsigned char>(c)) != 0; });
}

std::string file_type(mode_t mode) {
  if (S_ISDIR(mode)) {
    return "a directory";
  }
  if (S_ISFIFO(mode)) {
    return "a FIFO";
  }
  if (S_ISCHR(mode)) {
    return "a character device";
  }
  if (S_ISBLK(mode)) {
    return "a block device";
  }
  if (S_ISSOCK(mode)) {
    return "a socket";
  }
  return "not a regular file";
}

}  // namespace

// --- POSIX file operations ----------------------------------------------------------------------

int PosixFileOps::create_temp(std::string& path_template) {
  const int fd = mkostemp(path_template.data(), O_CLOEXEC);  // O_EXCL, mode 0600
  if (fd < 0) {
    return -errno;
  }
  // Held until the file is closed, so that remove_orphan_temp_files() in another process leaves
  // a save in progress alone (flock(2): the lock goes with the open file description, and the
  // kernel drops it when a killed saver's descriptors close). Advisory only: a file system
  // without flock support (ENOLCK) still saves.
  ::flock(fd, LOCK_EX);
  return fd;
}

int PosixFileOps::write_all(int fd, const char* data, std::size_t size) {
  while (size > 0) {
    const ssize_t n = ::write(fd, data, size);
    if (n < 0) {
      if (errno == EINTR) {
        continue;
      }
      return errno;
    }
    data += n;
    size -= static_cast<std::size_t>(n);
  }
  return 0;
}

int PosixFileOps::sync(int fd) {
  return ::fsync(fd) == 0 ? 0 : errno;
}

int PosixFileOps::close_fd(int fd) {
  return ::close(fd) == 0 ? 0 : errno;
}

int PosixFileOps::rename_file(const std::string& from, const std::string& to) {
  return std::rename(from.c_str(), to.c_str()) == 0 ? 0 : errno;
}

int PosixFileOps::sync_directory(const std::string& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (fd < 0) {
    return errno;
  }
  int e = ::fsync(fd) == 0 ? 0 : errno;
  // As PostgreSQL's fsync_fname_ext: some file systems refuse fsync on a directory.
  if (e == EINVAL || e == EBADF) {
    e = 0;
  }
  ::close(fd);
  return e;
}

int PosixFileOps::remove_file(const std::string& path) {
  return ::unlink(path.c_str()) == 0 ? 0 : errno;
}

std::string write_file_atomically(const std::string& path, const std::string& contents,
                                  FileOps& ops) {
  std::string tmp = path + kTempSuffix;
  const int fd = ops.create_temp(tmp);
  if (fd < 0) {
    return path + ": cannot create a temporary file in " + directory_of(path) + ": " +
           errno_text(-fd);
  }
  auto fail = [&](const char* step, int e, bool close_it) {
    if (close_it) {
      ops.close_fd(fd);
    }
    ops.remove_file(tmp);
    return path + ": " + step + " failed: " + errno_text(e) + "; the previous file is unchanged";
  };
  if (const int e = ops.write_all(fd, contents.data(), contents.size()); e != 0) {
    return fail("write of the temporary file", e, true);
  }
  if (const int e = ops.sync(fd); e != 0) {
    return fail("fsync of the temporary file", e, true);
  }
  if (const int e = ops.close_fd(fd); e != 0) {
    return fail("close of the temporary file", e, false);
  }
  if (const int e = ops.rename_file(tmp, path); e != 0) {
    return fail("rename over the target", e, false);
  }
  if (const int e = ops.sync_directory(directory_of(path)); e != 0) {
    // The new file is in place; only its durability across power loss is in doubt.
    return path + ": fsync of the directory " + directory_of(path) + " failed: " + errno_text(e) +
           "; the new file is in place but may not survive a power loss";
  }
  return {};
}

// --- GainStore ----------------------------------------------------------------------------------

GainStore::GainStore(std::string path, std::vector<double> bin_edges_mps, std::vector<double> k0)
    : path_(std::move(path)), table_(std::move(bin_edges_mps), std::move(k0), "GainStore") {}

GainLoadResult GainStore::load() {
  GainLoadResult result;
  for (std::size_t b = 0; b < bin_count(); ++b) {
    clear_learned(b);
  }
  // O_NONBLOCK: opening a FIFO without a writer returns at once instead of blocking (fifo(7));
  // for a regular file it changes nothing. The type and size are then taken from the opened
  // descriptor, so a file swapped after a path check cannot slip through.
  const int fd = ::open(path_.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
  if (fd < 0) {
    const int e = errno;
    if (e == ENOENT) {
      result.status = GainLoadResult::Status::kMissing;
      result.message = path_ + ": no gains file yet; using K0 for every speed bin";
      return result;
    }
    return rejected(result, "cannot open: " + errno_text(e));
  }
  const std::size_t limit = max_file_size();
  std::string text;
  std::string error;
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    error = "cannot read: fstat failed: " + errno_text(errno);
  } else if (!S_ISREG(st.st_mode)) {
    error = "cannot read: it is " + file_type(st.st_mode) + ", not a regular file";
  } else if (static_cast<std::uint64_t>(st.st_size) > limit) {
    error = too_large(static_cast<std::uint64_t>(st.st_size), limit);
  } else {
    // Never more than limit + 1 bytes, even if the file grows while it is read.
    detail::BoundedRead read =
        detail::read_bounded(fd, static_cast<std::size_t>(st.st_size), limit);
    if (read.error != 0) {
      error = "cannot read: " + errno_text(read.error);
    }
    text = std::move(read.text);
  }
  ::close(fd);
  if (!error.empty()) {
    return rejected(result, error);
  }
  return load_text(text);
}

TempCleanup GainStore::remove_orphan_temp_files() const {
  TempCleanup out;
  const std::string dir = directory_of(path_);
  const std::string base = base_of(path_);
  DIR* d = ::opendir(dir.c_str());
  if (d == nullptr) {
    if (errno != ENOENT) {
      out.problems.push_back("cannot list " + dir + ": " + errno_text(errno));
    }
  } else {
    const int dfd = ::dirfd(d);
    while (const dirent* e = ::readdir(d)) {
      const std::string name = e->d_name;
      if (!is_temp_name_of(name, base)) {
        continue;
      }
      // O_NOFOLLOW: a symbolic link with a temp name is not ours; it and its target stay.
      const int fd =
          ::openat(dfd, name.c_str(), O_RDONLY | O_NOFOLLOW | O_NONBLOCK | O_CLOEXEC | O_NOCTTY);
      if (fd < 0) {
        out.problems.push_back(name + " kept: cannot open: " + errno_text(errno));
        continue;
      }
      struct stat st {};
      std::string keep;
      if (::fstat(fd, &st) != 0) {
        keep = "fstat failed: " + errno_text(errno);
      } else if (!S_ISREG(st.st_mode)) {
        keep = "it is " + file_type(st.st_mode);
      } else if (st.st_uid != ::geteuid()) {
        keep = "owned by uid " + std::to_string(st.st_uid) + ", not by this process's user";
      } else if (::flock(fd, LOCK_EX | LOCK_NB) != 0 && errno == EWOULDBLOCK) {
        keep = "a save in progress holds its lock";
      } else if (::unlinkat(dfd, name.c_str(), 0) != 0) {
        keep = "cannot remove: " + errno_text(errno);
      }
      ::close(fd);
      if (keep.empty()) {
        out.removed.push_back(name);
      } else {
        out.problems.push_back(name + " kept: " + keep);
      }
    }
    ::closedir(d);
  }
  std::sort(out.removed.begin(), out.removed.end());
  std::sort(out.problems.begin(), out.problems.end());
  if (!out.removed.empty()) {
    out.message = "removed " + std::to_string(out.removed.size()) + " temporary file" +
                  (out.removed.size() == 1 ? "" : "s") + " of " + path_ +
                  " left by an interrupted save:";
    for (const std::string& n : out.removed) {
      out.message += " " + n;
    }
  }
  for (const std::string& p : out.problems) {
    out.message += (out.message.empty() ? "" : "; ") + std::string("temporary file ") + p;
  }
  return out;
}

std::string GainStore::save(FileOps& ops) const {
  return write_file_atomically(path_, serialize(), ops);
}

std::string GainStore::save() const {
  PosixFileOps ops;
  return save(ops);
}

}  // namespace adpilot::runtime
