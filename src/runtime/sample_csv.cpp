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

// Column name → index.
std::map<std::string, int> column_index(const CsvTable& table) {
  std::map<std::string, int> column;
  for (std::size_t c = 0; c < table.header.size(); ++c) {
    column[table.header[c]] = static_cast<int>(c);
  }
  return column;
}

// How many of the columns <prefix>1, <prefix>2, … are present, counted from 1 without a gap.
int numbered_columns(const std::map<std::string, int>& column, const char* prefix) {
  int n = 0;
  while (column.count(prefix + std::to_string(n + 1)) != 0) {
    ++n;
  }
  return n;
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
  std::map<std::string, int> column = column_index(table);
  StateSamples s;
  s.n = numbered_columns(column, "x");
  s.m = numbered_columns(column, "u");
  if (column.count("k") == 0) {
    throw CsvError(path + ":1: missing column 'k' (header must be k,x1..xn,u1..um[,episode])");
  }
  if (s.n == 0 || s.m == 0) {
    throw CsvError(path + ":1: need columns x1..xn and u1..um (header must be " +
                   "k,x1..xn,u1..um[,episode])");
  }
  const bool has_episode = column.count("episode") != 0;
  const std::size_t expected = 1 + s.n + s.m + (has_episode ? 1 : 0);
  if (table.header.size() != expected) {
    for (std::size_t c = 0; c < table.header.size(); ++c) {
      const std::string& h = table.header[c];
      bool known = h == "k" || h == "episode";
      for (int i = 1; i <= s.n; ++i) {
        known = known || h == "x" + std::to_string(i);
      }
      for (int i = 1; i <= s.m; ++i) {
        known = known || h == "u" + std::to_string(i);
      }
      if (!known) {
        throw CsvError(path + ":1:" + std::to_string(c + 1) + ": unexpected column '" + h +
                       "' (header must be k,x1..xn,u1..um[,episode])");
      }
    }
  }
  const int ck = column["k"];
  const int ce = has_episode ? column["episode"] : -1;
  s.rows = static_cast<int>(table.rows.size());
  auto pick = [&](const std::vector<double>& row, char prefix, int count) {
    std::vector<double> v(count);
    for (int i = 0; i < count; ++i) {
      v[i] = row[column[std::string(1, prefix) + std::to_string(i + 1)]];
    }
    return v;
  };
  for (std::size_t r = 0; r < table.rows.size(); ++r) {
    const auto& row = table.rows[r];
    const bool new_episode = r == 0 || (has_episode && row[ce] != table.rows[r - 1][ce]);
    if (new_episode) {
      ++s.episodes;
      continue;
    }
    const auto& prev = table.rows[r - 1];
    if (row[ck] != prev[ck] + 1.0) {
      ++s.gaps;
      continue;
    }
    s.transitions.push_back({pick(prev, 'x', s.n), pick(prev, 'u', s.m), pick(row, 'x', s.n)});
  }
  return s;
}

IoSamples io_samples_from_csv(const CsvTable& table, const std::string& path) {
  static const char* kLayout = "k,u1..um,y1..yr[,episode]";
  std::map<std::string, int> column = column_index(table);
  IoSamples s;
  s.m = numbered_columns(column, "u");
  s.r = numbered_columns(column, "y");
  if (column.count("k") == 0) {
    throw CsvError(path + ":1: missing column 'k' (header must be " + kLayout + ")");
  }
  if (s.m == 0 || s.r == 0) {
    throw CsvError(path + ":1: need columns u1..um and y1..yr (header must be " + kLayout + ")");
  }
  const bool has_episode = column.count("episode") != 0;
  for (std::size_t c = 0; c < table.header.size(); ++c) {
    const std::string& h = table.header[c];
    bool known = h == "k" || h == "episode";
    for (int i = 1; i <= s.m; ++i) {
      known = known || h == "u" + std::to_string(i);
    }
    for (int i = 1; i <= s.r; ++i) {
      known = known || h == "y" + std::to_string(i);
    }
    if (!known) {
      throw CsvError(path + ":1:" + std::to_string(c + 1) + ": unexpected column '" + h +
                     "' (header must be " + kLayout + ")");
    }
  }
  const int ck = column["k"];
  const int ce = has_episode ? column["episode"] : -1;
  auto pick = [&](const std::vector<double>& row, char prefix, int count) {
    std::vector<double> v(count);
    for (int i = 0; i < count; ++i) {
      v[i] = row[column[std::string(1, prefix) + std::to_string(i + 1)]];
    }
    return v;
  };
  for (std::size_t r = 0; r < table.rows.size(); ++r) {
    const auto& row = table.rows[r];
    IoSamples::Row out{pick(row, 'u', s.m), pick(row, 'y', s.r), false};
    if (r == 0 || (has_episode && row[ce] != table.rows[r - 1][ce])) {
      ++s.episodes;
      out.restart = true;
    } else if (row[ck] != table.rows[r - 1][ck] + 1.0) {
      ++s.gaps;
      out.restart = true;
    }
    s.rows.push_back(std::move(out));
  }
  return s;
}

}  // namespace adpilot::runtime
