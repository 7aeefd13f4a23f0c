// Learned feedback gains per speed bin, persisted atomically: temp file in the
// same directory, fsync, rename, fsync of the directory (PostgreSQL durable_rename). The text
// file carries a format tag, a version and a CRC-32 of everything before the checksum line, so a
// corrupt, truncated, wrong-version or foreign file is reported (path + what is wrong) and
// ignored: the schedule then falls back to K0. Lookups are RT-safe; load/save are not (file I/O).
// The table in memory is a control::GainSchedule.
//
// File format (version 1):
//   adpilot-gains
//   version=1
//   gain_size=4
//   bin_edges_mps=0,0.5,1,1.5
//   bin.0=k1,k2,k3,k4      (only learned bins; values printed with 17 significant digits)
//   crc32=0x1234abcd       (CRC-32/ISO-HDLC of all bytes before this line)
//
// Reading is bounded: only a regular file is read (a FIFO, device or directory is refused at
// once, never blocked on), and only up to max_file_size(), the longest file the writer can
// produce for the configured bins and gain size (every bin learned, every number 24 characters:
// 485 bytes for 3 bins of 4 gains, 2994 bytes for the largest configuration, 16 bins of 6
// gains).
// A save interrupted by a kill leaves "<file>.tmp.XXXXXX"; remove_orphan_temp_files() deletes
// those at start.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "adpilot/control/gain_schedule.hpp"

namespace adpilot::runtime {

// CRC-32/ISO-HDLC (zlib, PNG): reflected polynomial 0xEDB88320, init and xorout 0xFFFFFFFF.
// crc32("123456789") == 0xCBF43926. RT-safe (table in static storage, no allocation).
std::uint32_t crc32(const void* data, std::size_t size, std::uint32_t previous = 0);

// The file-system calls of an atomic replace, injected so tests can fail any step. Each returns
// 0 or the errno value.
class FileOps {
 public:
  virtual ~FileOps() = default;
  // mkstemp on a template ending in XXXXXX, which it rewrites; fd >= 0 or -errno.
  virtual int create_temp(std::string& path_template) = 0;
  virtual int write_all(int fd, const char* data, std::size_t size) = 0;  // loops on short writes
  virtual int sync(int fd) = 0;
  virtual int close_fd(int fd) = 0;
  virtual int rename_file(const std::string& from, const std::string& to) = 0;
  virtual int sync_directory(const std::string& dir) = 0;
  virtual int remove_file(const std::string& path) = 0;
};

class PosixFileOps final : public FileOps {
 public:
  int create_temp(std::string& path_template) override;
  int write_all(int fd, const char* data, std::size_t size) override;
  int sync(int fd) override;
  int close_fd(int fd) override;
  int rename_file(const std::string& from, const std::string& to) override;
  int sync_directory(const std::string& dir) override;
  int remove_file(const std::string& path) override;
};

// Replaces `path` with `contents` atomically and durably. On failure the previous file is left
// untouched, the temp file is removed, and the returned message names the path, the failing
// step and the errno text; empty string on success. Not RT-safe.
std::string write_file_atomically(const std::string& path, const std::string& contents,
                                  FileOps& ops);

// Outcome of GainStore::load().
struct GainLoadResult {
  enum class Status {
    kLoaded,    // file valid, its gains are in use
    kMissing,   // no file yet: K0 everywhere (normal on the first run)
    kRejected,  // file present but unusable: ignored, K0 everywhere; `message` says why
  };
  Status status = Status::kMissing;
  int learned_bins = 0;
  std::string message;  // "<path>: <what>" — for the log and the health message
};

// Outcome of GainStore::remove_orphan_temp_files().
struct TempCleanup {
  std::vector<std::string> removed;   // file names (in the gains file's directory), sorted
  std::vector<std::string> problems;  // "<name> kept: <why>" for candidates left in place
  std::string message;                // one line for the log; empty when there was nothing
};

// The gain file of a control::GainSchedule (the table itself, its bins and lookups, are
// control/gain_schedule.hpp): load, save, and the checks on the file.
class GainStore {
 public:
  // Throws std::invalid_argument (setup time) unless edges has >= 2 strictly increasing finite
  // values and k0 is non-empty and finite. Storage for every bin is allocated here.
  GainStore(std::string path, std::vector<double> bin_edges_mps, std::vector<double> k0);

  const std::string& path() const { return path_; }
  // The table as loaded (or as set): what a controller starts from.
  const control::GainSchedule& schedule() const { return table_; }

  // The table's lookups and changes (control::GainSchedule). RT-safe.
  std::size_t bin_count() const { return table_.bin_count(); }
  std::size_t gain_size() const { return table_.gain_size(); }
  std::size_t bin_of(double speed_mps) const { return table_.bin_of(speed_mps); }
  const std::vector<double>& gain_for_speed(double speed_mps) const {
    return table_.gain_for_speed(speed_mps);
  }
  const std::vector<double>& gain_for_bin(std::size_t bin) const {
    return table_.gain_for_bin(bin);
  }
  bool is_learned(std::size_t bin) const { return table_.is_learned(bin); }
  const std::vector<double>& k0() const { return table_.k0(); }
  bool set_learned(std::size_t bin, const double* gain, std::size_t size) {
    return table_.set_learned(bin, gain, size);
  }
  void clear_learned(std::size_t bin) { table_.clear_learned(bin); }

  // Reads the file at path(); never throws for file contents (only std::bad_alloc). On
  // kRejected / kMissing every bin is back to K0. Refuses, without blocking or reading it, a
  // path that is not a regular file or is larger than max_file_size(). Not RT-safe.
  GainLoadResult load();
  // load() on file contents already in memory (the same checks after reading; for tests and
  // the fuzz target).
  GainLoadResult load_text(const std::string& text);
  // The longest file serialize() can produce for this store's bins and gain size; larger files
  // are refused unread.
  std::size_t max_file_size() const;
  static std::size_t max_file_size(std::size_t bins, std::size_t gain_size);

  // Deletes the files an interrupted save() left beside path(): exactly the names
  // "<file name>.tmp." + 6 characters of [A-Za-z0-9] that mkstemp makes, and only regular files
  // of this user that no save in progress holds locked (symbolic links, directories and any
  // other name are left alone). For the daemon's start, before the first save. Not RT-safe.
  TempCleanup remove_orphan_temp_files() const;
  // Writes the learned bins atomically; empty string on success, else "<path>: <what>". The
  // previous file survives any failure. Not RT-safe; call from a non-real-time thread.
  std::string save(FileOps& ops) const;
  std::string save() const;

  // The file text for the current table (exposed for tests).
  std::string serialize() const;

 private:
  std::string parse_into(const std::string& text, std::vector<std::vector<double>>& gains,
                         std::vector<bool>& learned) const;
  GainLoadResult rejected(GainLoadResult result, const std::string& what) const;
  std::string too_large(std::uint64_t size, std::size_t limit) const;

  std::string path_;
  control::GainSchedule table_;
};

}  // namespace adpilot::runtime
