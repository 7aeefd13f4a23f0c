// libFuzzer target: inbound operator_command_t, decode() then telemetry::validate()
// (lcm_inbound_fuzz.hpp).
#define ADPILOT_FUZZ_MESSAGE adpilot::operator_command_t
#include "lcm_inbound_fuzz.hpp"
