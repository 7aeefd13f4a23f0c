// Recorded input/state samples as CSV: header `k,x1..xn,u1..um` with an optional `episode`
// column (rows of one episode are consecutive steps; episodes are independent runs), and the
// input/output layout `k,u1..um,y1..yr[,episode]` of output feedback. Strict: every error names
// the file, line and column.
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

// Input/output rows for output feedback (Algorithm 4): row k holds u_k (applied at step k) and
// y_k (measured at step k).
struct IoSamples {
  int m = 0;  // input dimension (columns u1..um)
  int r = 0;  // output dimension (columns y1..yr)
  struct Row {
    std::vector<double> u, y;
    bool restart = false;  // first row of an episode or after a gap: the history z restarts
  };
  std::vector<Row> rows;
  int episodes = 0;
  int gaps = 0;  // neighbouring rows of one episode whose k did not advance by exactly 1
};

// Interprets a table with header k, u1..um, y1..yr[, episode] (any column order).
// Throws CsvError naming the file and the missing / unexpected column.
IoSamples io_samples_from_csv(const CsvTable& table, const std::string& path);

}  // namespace adpilot::runtime
