// libFuzzer target: inbound leader_t, decode() then telemetry::validate() (lcm_inbound_fuzz.hpp).
#define ADPILOT_FUZZ_MESSAGE adpilot::leader_t
#include "lcm_inbound_fuzz.hpp"
