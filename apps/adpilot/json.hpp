// Minimal JSON text output for the CLI (numbers with round-trip precision).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

namespace adpilot::cli::json {

inline std::string number(double v) {
  if (!std::isfinite(v)) {
    return "null";
  }
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", v);
  return buf;
}

inline std::string quote(const std::string& s) {
  std::string out = "\"";
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (c == '\n') {
      out += "\\n";
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\u%04x", c);
      out += buf;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

inline std::string array(const std::vector<double>& v) {
  std::string out = "[";
  for (std::size_t i = 0; i < v.size(); ++i) {
    out += (i ? "," : "") + number(v[i]);
  }
  return out + "]";
}

// A matrix as an array of rows.
template <typename Derived>
std::string matrix(const Eigen::MatrixBase<Derived>& m) {
  std::string out = "[";
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    out += r ? ",[" : "[";
    for (Eigen::Index c = 0; c < m.cols(); ++c) {
      out += (c ? "," : "") + number(m(r, c));
    }
    out += "]";
  }
  return out + "]";
}

// Builds one JSON object key by key.
class Object {
 public:
  Object& raw(const std::string& key, const std::string& value) {
    text_ += (text_.empty() ? "{" : ",") + quote(key) + ":" + value;
    return *this;
  }
  Object& num(const std::string& key, double v) { return raw(key, number(v)); }
  Object& str(const std::string& key, const std::string& v) { return raw(key, quote(v)); }
  Object& boolean(const std::string& key, bool v) { return raw(key, v ? "true" : "false"); }
  std::string done() const { return (text_.empty() ? "{" : text_) + "}"; }

 private:
  std::string text_;
};

}  // namespace adpilot::cli::json
