// Raw learning window CSV: reader and writer.
#include "adpilot/ident/raw_window.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <sstream>

namespace adpilot::ident {
namespace {

constexpr const char* kColumns[] = {"t", "u", "y", "r", "v"};
constexpr int kColumnCount = 5;

// Allowed ranges of each column (broad physical limits; anything outside is a unit or sign
// mistake rather than a measurement).
struct Range {
  double lo;
  double hi;
};
constexpr Range kRanges[] = {
    {-1e9, 1e9},  // t (s)
    {-1.6, 1.6},  // u (rad): steering beyond ±π/2 is not a steering angle
    {-100, 100},  // y (m): lateral offset from the lane centre
    {-100, 100},  // r (rad/s)
    {-100, 100},  // v (m/s)
};

bool is_space(char c) {
  return c == ' ' || c == '\t' || c == '\r';
}

// [begin, end) of `s` without surrounding blanks.
std::pair<std::size_t, std::size_t> trimmed(const std::string& s, std::size_t begin,
                                            std::size_t end) {
  while (begin < end && is_space(s[begin])) {
    ++begin;
  }
  while (end > begin && is_space(s[end - 1])) {
    --end;
  }
  return {begin, end};
}

bool is_key_char(char c) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_' ||
         c == '.' || c == '-';
}

// "# key: value" → metadata; any other comment is ignored.
void parse_comment(const std::string& line, RawWindow* w) {
  auto [b, e] = trimmed(line, 1, line.size());
  const std::size_t colon = line.find(':', b);
  if (colon == std::string::npos || colon >= e || colon == b) {
    return;
  }
  for (std::size_t i = b; i < colon; ++i) {
    if (!is_key_char(line[i])) {
      return;
    }
  }
  const auto [vb, ve] = trimmed(line, colon + 1, e);
  w->metadata.emplace_back(line.substr(b, colon - b), line.substr(vb, ve - vb));
}

std::string format_number(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

// Numbers in messages: 15 significant digits read as written (1.9, not 1.8999999999999999).
std::string message_number(double v) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.15g", v);
  return buf;
}

}  // namespace

RawWindowError::RawWindowError(const std::string& file, int line, int column,
                               const std::string& message)
    : std::runtime_error(file + ":" + std::to_string(line) + ":" + std::to_string(column) + ": " +
                         message),
      file_(file),
      line_(line),
      column_(column),
      message_(message) {}

const std::string* RawWindow::find(const std::string& key) const {
  const std::string* out = nullptr;
  for (const auto& kv : metadata) {
    if (kv.first == key) {
      out = &kv.second;
    }
  }
  return out;
}

namespace {

using Fields = std::vector<std::pair<std::size_t, std::size_t>>;

// A line's comma-separated fields as [begin, end) offsets, each trimmed.
Fields split_fields(const std::string& line) {
  Fields fields;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= line.size(); ++i) {
    if (i == line.size() || line[i] == ',') {
      fields.push_back(trimmed(line, start, i));
      start = i + 1;
    }
  }
  return fields;
}

// The header must be exactly t,u,y,r,v.
void check_header(const std::string& file, int line_no, const std::string& line,
                  const Fields& fields) {
  for (int c = 0; c < kColumnCount; ++c) {
    const int column = c < static_cast<int>(fields.size()) ? static_cast<int>(fields[c].first) + 1
                                                           : static_cast<int>(line.size()) + 1;
    const std::string name = c < static_cast<int>(fields.size())
                                 ? line.substr(fields[c].first, fields[c].second - fields[c].first)
                                 : std::string();
    if (name != kColumns[c]) {
      throw RawWindowError(file, line_no, column,
                           "header must be 't,u,y,r,v'; column " + std::to_string(c + 1) + " is '" +
                               name + "', expected '" + kColumns[c] + "'");
    }
  }
  if (fields.size() != kColumnCount) {
    throw RawWindowError(file, line_no, static_cast<int>(fields[kColumnCount].first) + 1,
                         "header must be 't,u,y,r,v'; extra column after 'v'");
  }
}

// One data row: five cells, each empty or a finite number in its column's range; t present and
// at least one of u, y, r, v.
struct Row {
  double values[kColumnCount] = {};
  bool present[kColumnCount] = {};
};

Row parse_row(const std::string& file, int line_no, const std::string& line, const Fields& fields) {
  if (fields.size() != kColumnCount) {
    const int column = fields.size() > kColumnCount
                           ? static_cast<int>(fields[kColumnCount].first) + 1
                           : static_cast<int>(line.size()) + 1;
    throw RawWindowError(file, line_no, column,
                         "expected 5 cells (t,u,y,r,v), found " + std::to_string(fields.size()));
  }
  Row row;
  for (int c = 0; c < kColumnCount; ++c) {
    const auto [b, e] = fields[c];
    const int column = static_cast<int>(b) + 1;
    if (b == e) {
      continue;
    }
    const std::string cell = line.substr(b, e - b);
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(cell.c_str(), &end);
    if (end != cell.c_str() + cell.size() || errno == ERANGE || !std::isfinite(v)) {
      throw RawWindowError(file, line_no, column,
                           std::string(kColumns[c]) + ": '" + cell + "' is not a finite number");
    }
    if (v < kRanges[c].lo || v > kRanges[c].hi) {
      throw RawWindowError(file, line_no, column,
                           std::string(kColumns[c]) + " = " + cell + " is outside [" +
                               message_number(kRanges[c].lo) + ", " +
                               message_number(kRanges[c].hi) + "]");
    }
    row.values[c] = v;
    row.present[c] = true;
  }
  if (!row.present[0]) {
    throw RawWindowError(file, line_no, static_cast<int>(fields[0].first) + 1,
                         "t is empty (every row needs its time)");
  }
  if (!row.present[1] && !row.present[2] && !row.present[3] && !row.present[4]) {
    throw RawWindowError(file, line_no, static_cast<int>(fields[1].first) + 1,
                         "row has only t (every row needs at least one of u, y, r, v)");
  }
  return row;
}

// What the whole file must have: a header, some u, enough fixes.
void check_complete(const RawWindow& w, const std::string& file, bool header_seen, int header_line,
                    int end_line, const RawWindowReadOptions& options) {
  if (!header_seen) {
    throw RawWindowError(file, end_line, 1, "no header line 't,u,y,r,v'");
  }
  if (w.u.empty()) {
    throw RawWindowError(file, header_line, 3,
                         "no u: the applied steering is needed (no row has a u value)");
  }
  if (static_cast<int>(w.y.size()) < options.min_fixes) {
    throw RawWindowError(file, header_line, 5,
                         "too few fixes: " + std::to_string(w.y.size()) + " y values, at least " +
                             std::to_string(options.min_fixes) + " needed");
  }
}

}  // namespace

RawWindow parse_raw_window(const std::string& text, const std::string& file,
                           const RawWindowReadOptions& options) {
  RawWindow w;
  std::vector<TimedValue>* series[kColumnCount] = {nullptr, &w.u, &w.y, &w.r, &w.v};
  bool header_seen = false;
  int line_no = 0;
  int header_line = 0;
  double last_t = -std::numeric_limits<double>::infinity();
  int last_t_line = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    std::size_t nl = text.find('\n', pos);
    if (nl == std::string::npos) {
      nl = text.size();
    }
    const std::string line = text.substr(pos, nl - pos);
    pos = nl + 1;
    ++line_no;
    const auto [lb, le] = trimmed(line, 0, line.size());
    if (lb == le) {
      continue;  // blank line
    }
    if (line[lb] == '#') {
      parse_comment(line.substr(lb, le - lb), &w);
      continue;
    }
    const Fields fields = split_fields(line);
    if (!header_seen) {
      check_header(file, line_no, line, fields);
      header_seen = true;
      header_line = line_no;
      continue;
    }
    const Row row = parse_row(file, line_no, line, fields);
    if (row.values[0] < last_t) {
      throw RawWindowError(file, line_no, static_cast<int>(fields[0].first) + 1,
                           "t = " + message_number(row.values[0]) + " decreases (line " +
                               std::to_string(last_t_line) + " has t = " + message_number(last_t) +
                               "); t must be non-decreasing");
    }
    last_t = row.values[0];
    last_t_line = line_no;
    for (int c = 1; c < kColumnCount; ++c) {
      if (row.present[c]) {
        series[c]->push_back({row.values[0], row.values[c]});
      }
    }
  }
  check_complete(w, file, header_seen, header_line, line_no + 1, options);
  return w;
}

std::string format_raw_window(const RawWindow& w) {
  std::string out;
  for (const auto& kv : w.metadata) {
    out += "# " + kv.first + ": " + kv.second + "\n";
  }
  out += "t,u,y,r,v\n";
  const std::vector<TimedValue>* series[4] = {&w.u, &w.y, &w.r, &w.v};
  std::size_t next[4] = {0, 0, 0, 0};
  for (;;) {
    double t = std::numeric_limits<double>::infinity();
    for (int s = 0; s < 4; ++s) {
      if (next[s] < series[s]->size()) {
        t = std::min(t, (*series[s])[next[s]].t);
      }
    }
    if (t == std::numeric_limits<double>::infinity()) {
      break;
    }
    out += format_number(t);
    for (int s = 0; s < 4; ++s) {
      out += ',';
      if (next[s] < series[s]->size() && (*series[s])[next[s]].t == t) {
        out += format_number((*series[s])[next[s]].value);
        ++next[s];
      }
    }
    out += '\n';
  }
  return out;
}

}  // namespace adpilot::ident
