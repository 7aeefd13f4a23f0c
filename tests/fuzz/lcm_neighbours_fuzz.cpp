// libFuzzer target: inbound neighbours_t, decode() then telemetry::validate()
// (lcm_inbound_fuzz.hpp).
#define ADPILOT_FUZZ_MESSAGE adpilot::neighbours_t
#include "lcm_inbound_fuzz.hpp"
