// Raw learning windows (ident/raw_window.hpp) as files: the file half of the pure CSV module.
#pragma once

#include <string>

#include "adpilot/control/window_recorder.hpp"
#include "adpilot/ident/raw_window.hpp"

namespace adpilot::runtime {

// Reads and parses the file at `path`. Throws ident::RawWindowError (also when it cannot be
// read).
ident::RawWindow read_raw_window_file(const std::string& path,
                                      const ident::RawWindowReadOptions& options = {});

// Writes ident::format_raw_window(w) to `path`; throws std::runtime_error when the file cannot be
// written.
void write_raw_window_file(const ident::RawWindow& w, const std::string& path);

// The window a controller recorded (control::WindowRecorder) as the file's content: times in s
// from the window's start, each series sorted by time (a late fix the filter replayed arrives
// out of order), `metadata` first. Allocates; not for the control loop.
ident::RawWindow to_raw_window(const control::WindowRecorder& recorded,
                               std::vector<std::pair<std::string, std::string>> metadata);

}  // namespace adpilot::runtime
