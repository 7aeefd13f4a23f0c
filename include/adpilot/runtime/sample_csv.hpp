// Recorded input/state samples as CSV: header `k,x1..xn,u1..um` with an optional `episode`
// column (rows of one episode are consecutive steps; episodes are independent runs). Strict:
// every error names the file, line and column.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

namespace adpilot::runtime {

class CsvError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A numeric table: every field must parse as a finite number.
struct CsvTable {
  std::vector<std::string> header;
  std::vector<std::vector<double>> rows;
  std::vector<int> line_numbers;  // source line of each row (1-based)
};

// Throws CsvError("FILE:LINE:COLUMN: …") for a missing file, an empty file, a wrong field
// count, a non-numeric / NaN / infinite field, or duplicate header names.
CsvTable read_numeric_csv(const std::string& path);

struct StateSamples {
  int n = 0;  // state dimension (columns x1..xn)
  int m = 0;  // input dimension (columns u1..um)
  struct Transition {
    std::vector<double> x, u, x_next;
  };
  std::vector<Transition> transitions;  // consecutive rows (same episode, k → k + 1)
  int rows = 0;
  int episodes = 0;
  int gaps = 0;  // neighbouring rows of one episode whose k did not advance by exactly 1
};

// Interprets a table with header k, x1..xn, u1..um[, episode] (any column order).
// Throws CsvError naming the file and the missing / unexpected column.
StateSamples state_samples_from_csv(const CsvTable& table, const std::string& path);

}  // namespace adpilot::runtime
