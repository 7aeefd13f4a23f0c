// Strict numeric CSV reading, the k,x1..xn,u1..um[,episode] sample layout and the
// k,u1..um,y1..yr[,episode] input/output layout.
#include "adpilot/runtime/sample_csv.hpp"

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>

namespace adpilot::runtime {

namespace {

std::vector<std::string> split(const std::string& line) {
  std::vector<std::string> out;
  std::string field;
  for (char c : line) {
    if (c == ',') {
      out.push_back(field);
      field.clear();
    } else if (c != '\r') {
      field.push_back(c);
    }
  }
  out.push_back(field);
  return out;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) {
    return {};
  }
  const auto e = s.find_last_not_of(" \t");
  return s.substr(b, e - b + 1);
}

std::string at(const std::string& path, int line, int column) {
  return path + ":" + std::to_string(line) + ":" + std::to_string(column) + ": ";
}

// The columns of a sample table: k, <a>1..<a>A, <b>1..<b>B and an optional episode, in any order
// (x, u for state samples; u, y for input/output samples).
struct Columns {
  std::map<std::string, int> index;
  int a = 0, b = 0;  // how many <a>i and <b>i columns
  int k = -1, episode = -1;

  std::vector<double> pick(const std::vector<double>& row, char prefix, int count) const {
    std::vector<double> v(static_cast<std::size_t>(count));
    for (int i = 0; i < count; ++i) {
      v[static_cast<std::size_t>(i)] =
          row[static_cast<std::size_t>(index.at(std::string(1, prefix) + std::to_string(i + 1)))];
    }
    return v;
  }

  enum class Link { kContinues, kNewEpisode, kGap };
  // How row r follows row r − 1: same episode and k + 1, a new episode (or the first row), or a
  // gap in k.
  Link link(const CsvTable& table, std::size_t r) const {
    const auto& row = table.rows[r];
    if (r == 0 || (episode >= 0 && row[static_cast<std::size_t>(episode)] !=
                                       table.rows[r - 1][static_cast<std::size_t>(episode)])) {
      return Link::kNewEpisode;
    }
    const auto ck = static_cast<std::size_t>(k);
    return row[ck] != table.rows[r - 1][ck] + 1.0 ? Link::kGap : Link::kContinues;
  }
};

// How many of the columns <prefix>1, <prefix>2, … are present, counted from 1 without a gap.
int numbered_columns(const std::map<std::string, int>& column, char prefix) {
  int n = 0;
  while (column.count(std::string(1, prefix) + std::to_string(n + 1)) != 0) {
    ++n;
  }
  return n;
}

// Reads and checks the header for the layout k,<a>1..<a><an>,<b>1..<b><bn>[,episode]
// (an, bn: the letters naming the dimensions in messages). Throws CsvError naming the file and
// the missing or unexpected column.
Columns read_columns(const CsvTable& table, const std::string& path, char a, char an, char b,
                     char bn) {
  const auto range = [](char c, char n) {
    return std::string(1, c) + "1.." + std::string(1, c) + std::string(1, n);
  };
  const std::string layout = "k," + range(a, an) + "," + range(b, bn) + "[,episode]";
  Columns c;
  for (std::size_t i = 0; i < table.header.size(); ++i) {
    c.index[table.header[i]] = static_cast<int>(i);
  }
  c.a = numbered_columns(c.index, a);
  c.b = numbered_columns(c.index, b);
  if (c.index.count("k") == 0) {
    throw CsvError(path + ":1: missing column 'k' (header must be " + layout + ")");
  }
  if (c.a == 0 || c.b == 0) {
    throw CsvError(path + ":1: need columns " + range(a, an) + " and " + range(b, bn) +
                   " (header must be " + layout + ")");
  }
  for (std::size_t i = 0; i < table.header.size(); ++i) {
    const std::string& h = table.header[i];
    bool known = h == "k" || h == "episode";
    for (int j = 1; j <= c.a; ++j) {
      known = known || h == std::string(1, a) + std::to_string(j);
    }
    for (int j = 1; j <= c.b; ++j) {
      known = known || h == std::string(1, b) + std::to_string(j);
    }
    if (!known) {
      throw CsvError(path + ":1:" + std::to_string(i + 1) + ": unexpected column '" + h +
                     "' (header must be " + layout + ")");
    }
  }
  c.k = c.index.at("k");
  c.episode = c.index.count("episode") != 0 ? c.index.at("episode") : -1;
  return c;
}

}  // namespace

CsvTable read_numeric_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) {
    throw CsvError(path + ": cannot open the file");
  }
  CsvTable table;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (trim(line).empty()) {
      continue;
    }
    const auto fields = split(line);
    if (table.header.empty()) {
      for (std::size_t c = 0; c < fields.size(); ++c) {
        const std::string name = trim(fields[c]);
        if (name.empty()) {
          throw CsvError(at(path, line_no, static_cast<int>(c) + 1) + "empty column name");
        }
        for (const auto& h : table.header) {
          if (h == name) {
            throw CsvError(at(path, line_no, static_cast<int>(c) + 1) + "duplicate column '" +
                           name + "'");
          }
        }
        table.header.push_back(name);
      }
      continue;
    }
    if (fields.size() != table.header.size()) {
      throw CsvError(
          at(path, line_no, static_cast<int>(std::min(fields.size(), table.header.size())) + 1) +
          "expected " + std::to_string(table.header.size()) + " fields, found " +
          std::to_string(fields.size()));
    }
    std::vector<double> row;
    row.reserve(fields.size());
    for (std::size_t c = 0; c < fields.size(); ++c) {
      const std::string text = trim(fields[c]);
      errno = 0;
      char* end = nullptr;
      const double v = std::strtod(text.c_str(), &end);
      if (text.empty() || end != text.c_str() + text.size() || errno == ERANGE ||
          !std::isfinite(v)) {
        throw CsvError(at(path, line_no, static_cast<int>(c) + 1) + "column '" + table.header[c] +
                       "': '" + text + "' is not a finite number");
      }
      row.push_back(v);
    }
    table.rows.push_back(std::move(row));
    table.line_numbers.push_back(line_no);
  }
  if (table.header.empty()) {
    throw CsvError(path + ": the file is empty (expected a header line)");
  }
  return table;
}

StateSamples state_samples_from_csv(const CsvTable& table, const std::string& path) {
  const Columns c = read_columns(table, path, 'x', 'n', 'u', 'm');
  StateSamples s;
  s.n = c.a;
  s.m = c.b;
  s.rows = static_cast<int>(table.rows.size());
  for (std::size_t r = 0; r < table.rows.size(); ++r) {
    switch (c.link(table, r)) {
      case Columns::Link::kNewEpisode:
        ++s.episodes;
        break;
      case Columns::Link::kGap:
        ++s.gaps;
        break;
      case Columns::Link::kContinues: {
        const auto& prev = table.rows[r - 1];
        s.transitions.push_back(
            {c.pick(prev, 'x', s.n), c.pick(prev, 'u', s.m), c.pick(table.rows[r], 'x', s.n)});
        break;
      }
    }
  }
  return s;
}

IoSamples io_samples_from_csv(const CsvTable& table, const std::string& path) {
  const Columns c = read_columns(table, path, 'u', 'm', 'y', 'r');
  IoSamples s;
  s.m = c.a;
  s.r = c.b;
  for (std::size_t r = 0; r < table.rows.size(); ++r) {
    const auto& row = table.rows[r];
    IoSamples::Row out{c.pick(row, 'u', s.m), c.pick(row, 'y', s.r), false};
    switch (c.link(table, r)) {
      case Columns::Link::kNewEpisode:
        ++s.episodes;
        out.restart = true;
        break;
      case Columns::Link::kGap:
        ++s.gaps;
        out.restart = true;
        break;
      case Columns::Link::kContinues:
        break;
    }
    s.rows.push_back(std::move(out));
  }
  return s;
}

}  // namespace adpilot::runtime
