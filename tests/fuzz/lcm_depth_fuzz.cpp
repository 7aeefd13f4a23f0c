// libFuzzer target: inbound depth_t, decode() then telemetry::validate() (lcm_inbound_fuzz.hpp).
#define ADPILOT_FUZZ_MESSAGE adpilot::depth_t
#include "lcm_inbound_fuzz.hpp"
