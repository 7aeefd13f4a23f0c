// Raw learning windows as files (runtime/raw_window_file.hpp).
#include "adpilot/runtime/raw_window_file.hpp"

#include <algorithm>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace adpilot::runtime {

ident::RawWindow read_raw_window_file(const std::string& path,
                                      const ident::RawWindowReadOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    throw ident::RawWindowError(path, 0, 0, "cannot open the file for reading");
  }
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) {
    throw ident::RawWindowError(path, 0, 0, "read error");
  }
  return ident::parse_raw_window(s.str(), path, options);
}

void write_raw_window_file(const ident::RawWindow& w, const std::string& path) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) {
    throw std::runtime_error(path + ": cannot open the file for writing");
  }
  out << ident::format_raw_window(w);
  out.flush();
  if (!out) {
    throw std::runtime_error(path + ": write error");
  }
}

ident::RawWindow to_raw_window(const control::WindowRecorder& recorded,
                               std::vector<std::pair<std::string, std::string>> metadata) {
  ident::RawWindow w;
  w.metadata = std::move(metadata);
  const auto series = [&recorded](const control::WindowRecorder::Series& s) {
    std::vector<ident::TimedValue> out(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) {
      out[i].t = 1e-6 * static_cast<double>(s[i].utime_us - recorded.start_us());
      out[i].value = s[i].value;
    }
    std::stable_sort(
        out.begin(), out.end(),
        [](const ident::TimedValue& a, const ident::TimedValue& b) { return a.t < b.t; });
    return out;
  };
  w.u = series(recorded.u());
  w.y = series(recorded.y());
  w.r = series(recorded.r());
  w.v = series(recorded.v());
  return w;
}

}  // namespace adpilot::runtime
