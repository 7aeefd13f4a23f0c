// Loads the simulator's configuration (config/sim.yaml) into the lane-change experiment.
#pragma once

#include <string>

#include "adpilot/experiments/lane_change.hpp"

namespace adpilot::experiments {

// Reads and validates the whole file; throws ConfigError naming file, line, key and range.
LaneChangeConfig load_lane_change_config(const std::string& path);

}  // namespace adpilot::experiments
