// The gain file's format (gain_store.hpp): version 1 is the magic line, version=N, gain_size,
// bin_edges_mps, one bin.B line per learned bin with 17 significant digits, and a CRC-32 (IEEE
// 802.3, reflected 0xEDB88320) over everything before the checksum line. The file half of the
// store (atomic replace, cleanup, bounded reads) is gain_store.cpp.
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

#include "adpilot/runtime/gain_store.hpp"

namespace adpilot::runtime {

namespace {

constexpr const char* kMagic = "adpilot-gains";

constexpr int kVersion = 1;

constexpr std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> table{};
  for (std::uint32_t i = 0; i < 256; ++i) {
    std::uint32_t c = i;
    for (int k = 0; k < 8; ++k) {
      c = (c & 1U) != 0 ? 0xEDB88320U ^ (c >> 1) : c >> 1;
    }
    table[i] = c;
  }
  return table;
}

constexpr std::array<std::uint32_t, 256> kCrcTable = make_crc_table();

std::string hex32(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "0x%08x", v);
  return buf;
}

std::string format_double(double v) {
  char buf[40];
  std::snprintf(buf, sizeof(buf), "%.17g", v);
  return buf;
}

std::string join(const std::vector<double>& v) {
  std::string out;
  for (std::size_t i = 0; i < v.size(); ++i) {
    out += (i == 0 ? "" : ",") + format_double(v[i]);
  }
  return out;
}

// Strict: the whole field must be a finite number. ERANGE alone is not an error: strtod() also
// sets it on underflow (C11 7.22.1.3), which includes every subnormal value the writer prints
// exactly; overflow gives HUGE_VAL, refused as not finite.
bool parse_double(const std::string& s, double& out) {
  if (s.empty() || std::isspace(static_cast<unsigned char>(s[0])) != 0) {
    return false;
  }
  char* end = nullptr;
  errno = 0;
  out = std::strtod(s.c_str(), &end);
  return (errno == 0 || errno == ERANGE) && end == s.c_str() + s.size() && std::isfinite(out);
}

bool parse_list(const std::string& s, std::vector<double>& out) {
  out.clear();
  std::size_t begin = 0;
  while (true) {
    const std::size_t comma = s.find(',', begin);
    double v = 0;
    if (!parse_double(
            s.substr(begin, comma == std::string::npos ? std::string::npos : comma - begin), v)) {
      return false;
    }
    out.push_back(v);
    if (comma == std::string::npos) {
      return true;
    }
    begin = comma + 1;
  }
}

bool parse_uint(const std::string& s, unsigned long& out, int base = 10) {
  if (s.empty() || s[0] == '-' || s[0] == '+' || std::isspace(static_cast<unsigned char>(s[0]))) {
    return false;
  }
  char* end = nullptr;
  errno = 0;
  out = std::strtoul(s.c_str(), &end, base);
  return errno == 0 && end == s.c_str() + s.size();
}

std::size_t decimal_digits(std::size_t v) {
  std::size_t n = 1;
  while (v >= 10) {
    v /= 10;
    ++n;
  }
  return n;
}

// The longest "%.17g" text of a finite double: "-1.2345678901234567e-308" (sign, 17 significant
// digits with the point, "e", exponent sign, 3 exponent digits).
constexpr std::size_t kMaxNumberChars = 24;

}  // namespace

std::uint32_t crc32(const void* data, std::size_t size, std::uint32_t previous) {
  const auto* p = static_cast<const unsigned char*>(data);
  std::uint32_t c = previous ^ 0xFFFFFFFFU;
  for (std::size_t i = 0; i < size; ++i) {
    c = kCrcTable[(c ^ p[i]) & 0xFFU] ^ (c >> 8);
  }
  return c ^ 0xFFFFFFFFU;
}

std::string GainStore::serialize() const {
  std::string body = std::string(kMagic) + "\n";
  body += "version=" + std::to_string(kVersion) + "\n";
  body += "gain_size=" + std::to_string(gain_size()) + "\n";
  body += "bin_edges_mps=" + join(table_.bin_edges_mps()) + "\n";
  for (std::size_t b = 0; b < bin_count(); ++b) {
    if (table_.is_learned(b)) {
      body += "bin." + std::to_string(b) + "=" + join(table_.gain_for_bin(b)) + "\n";
    }
  }
  return body + "crc32=" + hex32(crc32(body.data(), body.size())) + "\n";
}

namespace {

// Lines 1 and 2: the magic and the format version (which decides the rest of the layout,
// including the checksum, so it is checked first). Empty when both are right.
std::string check_header(const std::string& text) {
  const std::size_t first_nl = text.find('\n');
  const std::string first = text.substr(0, first_nl);
  if (first != kMagic) {
    return "not an adpilot gains file (first line is '" + first.substr(0, 40) + "', expected '" +
           kMagic + "')";
  }
  const std::size_t second_end =
      first_nl == std::string::npos ? std::string::npos : text.find('\n', first_nl + 1);
  const std::string second =
      first_nl == std::string::npos
          ? std::string()
          : text.substr(first_nl + 1, second_end == std::string::npos ? std::string::npos
                                                                      : second_end - first_nl - 1);
  unsigned long version = 0;
  if (second.rfind("version=", 0) != 0 || !parse_uint(second.substr(8), version)) {
    return "truncated or malformed: line 2 must be 'version=N', got '" + second.substr(0, 40) + "'";
  }
  if (version != static_cast<unsigned long>(kVersion)) {
    return "unsupported format version " + std::to_string(version) + " (this build reads version " +
           std::to_string(kVersion) + ")";
  }
  return {};
}

// The last line, crc32=0xXXXXXXXX over everything before it. Empty when it matches; the body's
// size (up to and including its last newline) in `body_size`.
std::string check_checksum(const std::string& text, std::size_t& body_size) {
  const std::size_t crc_pos = text.rfind("\ncrc32=");
  if (crc_pos == std::string::npos) {
    return "truncated: no 'crc32=' line at the end";
  }
  body_size = crc_pos + 1;
  std::string crc_line = text.substr(body_size);
  if (crc_line.empty() || crc_line.back() != '\n') {
    return "truncated: the checksum line is incomplete";
  }
  crc_line.pop_back();
  if (crc_line.find('\n') != std::string::npos) {
    return "malformed: data after the checksum line";
  }
  unsigned long stored = 0;
  const std::string hex = crc_line.substr(6);
  if (hex.size() != 10 || hex.rfind("0x", 0) != 0 || !parse_uint(hex.substr(2), stored, 16)) {
    return "malformed checksum line '" + crc_line.substr(0, 40) + "'";
  }
  const std::uint32_t actual = crc32(text.data(), body_size);
  if (actual != static_cast<std::uint32_t>(stored)) {
    return "checksum mismatch (file says " + hex + ", contents give " + hex32(actual) +
           "): the file is corrupt";
  }
  return {};
}

// The body's key=value lines, checked strictly against the configuration (a valid CRC over a
// hand-edited file is still refused when a line is wrong).
class BodyParser {
 public:
  BodyParser(const control::GainSchedule& table, std::vector<std::vector<double>>& gains,
             std::vector<bool>& learned)
      : table_(table), gains_(gains), learned_(learned) {}

  // One line; empty when it is good.
  std::string line(const std::string& line, const std::string& where) {
    const std::size_t eq = line.find('=');
    if (eq == std::string::npos) {
      return where + "expected key=value, got '" + line.substr(0, 40) + "'";
    }
    const std::string key = line.substr(0, eq);
    const std::string value = line.substr(eq + 1);
    if (key == "gain_size") {
      return gain_size(value, where);
    }
    if (key == "bin_edges_mps") {
      return bin_edges(value, where);
    }
    if (key.rfind("bin.", 0) == 0) {
      return bin_gain(key.substr(4), value, where);
    }
    return where + "unknown key '" + key.substr(0, 40) + "'";
  }

  // After the last line: both configuration lines must have been there.
  std::string finish() const {
    if (!have_size_ || !have_edges_) {
      return std::string("missing ") + (have_size_ ? "bin_edges_mps" : "gain_size") + " line";
    }
    return {};
  }

 private:
  std::string gain_size(const std::string& value, const std::string& where) {
    unsigned long n = 0;
    if (!parse_uint(value, n)) {
      return where + "gain_size '" + value + "' is not a number";
    }
    if (n != table_.gain_size()) {
      return where + "gain_size " + value + " does not match the configured K0 size " +
             std::to_string(table_.gain_size()) + " (file written for another configuration)";
    }
    have_size_ = true;
    return {};
  }

  std::string bin_edges(const std::string& value, const std::string& where) {
    std::vector<double> edges;
    if (!parse_list(value, edges)) {
      return where + "bin_edges_mps is not a list of finite numbers";
    }
    if (edges != table_.bin_edges_mps()) {
      return where + "bin_edges_mps " + value + " differ from the configured " +
             join(table_.bin_edges_mps()) + " (file written for another configuration)";
    }
    have_edges_ = true;
    return {};
  }

  std::string bin_gain(const std::string& index, const std::string& value,
                       const std::string& where) {
    unsigned long bin = 0;
    if (!parse_uint(index, bin) || bin >= table_.bin_count()) {
      return where + "bin index '" + index + "' is not in 0.." +
             std::to_string(table_.bin_count() - 1);
    }
    if (learned_[bin]) {
      return where + "bin " + std::to_string(bin) + " appears twice";
    }
    std::vector<double> k;
    if (!parse_list(value, k)) {
      return where + "gain of bin " + std::to_string(bin) + " is not a list of finite numbers";
    }
    if (k.size() != table_.gain_size()) {
      return where + "gain of bin " + std::to_string(bin) + " has " + std::to_string(k.size()) +
             " values, expected " + std::to_string(table_.gain_size());
    }
    gains_[bin] = std::move(k);
    learned_[bin] = true;
    return {};
  }

  const control::GainSchedule& table_;
  std::vector<std::vector<double>>& gains_;
  std::vector<bool>& learned_;
  bool have_size_ = false;
  bool have_edges_ = false;
};

}  // namespace

std::string GainStore::parse_into(const std::string& text, std::vector<std::vector<double>>& gains,
                                  std::vector<bool>& learned) const {
  if (text.empty()) {
    return "empty file";
  }
  if (std::string error = check_header(text); !error.empty()) {
    return error;
  }
  std::size_t body_size = 0;
  if (std::string error = check_checksum(text, body_size); !error.empty()) {
    return error;
  }
  std::istringstream lines(text.substr(0, body_size));
  std::string line;
  int line_no = 0;
  BodyParser body(table_, gains, learned);
  while (std::getline(lines, line)) {
    ++line_no;
    if (line_no <= 2) {
      continue;  // magic and version, checked above
    }
    if (std::string error = body.line(line, "line " + std::to_string(line_no) + ": ");
        !error.empty()) {
      return error;
    }
  }
  return body.finish();
}

std::size_t GainStore::max_file_size(std::size_t bins, std::size_t gain_size) {
  // The layout of serialize() with every bin learned and every number at its longest.
  const std::size_t edges = bins + 1;
  std::size_t n = std::strlen(kMagic) + 1;
  n += std::strlen("version=") + decimal_digits(static_cast<std::size_t>(kVersion)) + 1;
  n += std::strlen("gain_size=") + decimal_digits(gain_size) + 1;
  n += std::strlen("bin_edges_mps=") + edges * kMaxNumberChars + (edges - 1) + 1;
  const std::size_t row = gain_size * kMaxNumberChars + (gain_size - 1) + 1;
  for (std::size_t b = 0; b < bins; ++b) {
    n += std::strlen("bin.") + decimal_digits(b) + 1 + row;
  }
  return n + std::strlen("crc32=0x12345678\n");
}

std::size_t GainStore::max_file_size() const {
  return max_file_size(bin_count(), gain_size());
}

GainLoadResult GainStore::rejected(GainLoadResult result, const std::string& what) const {
  result.status = GainLoadResult::Status::kRejected;
  result.learned_bins = 0;
  result.message = path_ + ": " + what + "; ignoring it, using K0 for every speed bin";
  return result;
}

std::string GainStore::too_large(std::uint64_t size, std::size_t limit) const {
  return "too large: " + std::to_string(size) + " bytes, more than the " + std::to_string(limit) +
         " bytes a version-" + std::to_string(kVersion) + " gains file for " +
         std::to_string(bin_count()) + " speed bins of " + std::to_string(gain_size()) +
         " gains can have";
}

GainLoadResult GainStore::load_text(const std::string& text) {
  GainLoadResult result;
  for (std::size_t b = 0; b < bin_count(); ++b) {
    clear_learned(b);
  }
  if (text.size() > max_file_size()) {
    return rejected(result, too_large(text.size(), max_file_size()));
  }
  std::vector<std::vector<double>> gains(bin_count(), table_.k0());
  std::vector<bool> learned(bin_count(), false);
  const std::string error = parse_into(text, gains, learned);
  if (!error.empty()) {
    return rejected(result, error);
  }
  for (std::size_t b = 0; b < bin_count(); ++b) {
    if (learned[b]) {
      set_learned(b, gains[b].data(), gains[b].size());
      ++result.learned_bins;
    }
  }
  result.status = GainLoadResult::Status::kLoaded;
  result.message = path_ + ": loaded learned gains for " + std::to_string(result.learned_bins) +
                   " of " + std::to_string(bin_count()) + " speed bins";
  return result;
}

}  // namespace adpilot::runtime
