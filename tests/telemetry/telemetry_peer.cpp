// The other process of the two-process udpm test: runs the real Telemetry (own lcm::LCM) as a
// 200 Hz loop would, offering the demo frame every tick and draining commands. It exits 0 once
// it has accepted a STOP addressed to it after refusing at least one invalid command, 3 if that
// does not happen within the time limit, 2 if LCM cannot start.
//   telemetry_peer URL OWN_VEHICLE_ID SECONDS
#include <time.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "adpilot/telemetry/demo.hpp"
#include "adpilot/telemetry/telemetry.hpp"

namespace {

std::int64_t wall_utime_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: telemetry_peer URL OWN_VEHICLE_ID SECONDS\n");
    return 2;
  }
  adpilot::telemetry::TelemetryConfig config;
  config.url = argv[1];
  config.limits.own_vehicle_id = std::atoi(argv[2]);
  const double seconds = std::atof(argv[3]);

  adpilot::telemetry::Telemetry telemetry(config);
  std::string error;
  if (!telemetry.start(&error)) {
    std::fprintf(stderr, "telemetry_peer: %s\n", error.c_str());
    return 2;
  }
  auto& pub = telemetry.publisher();
  auto& in = telemetry.inbound();

  constexpr long kPeriodNs = 5'000'000;  // 200 Hz, absolute deadlines
  timespec next{};
  clock_gettime(CLOCK_MONOTONIC, &next);
  adpilot::telemetry::DemoFrame frame;
  adpilot::operator_command_t commands[8];
  bool stopped = false;
  const long ticks = static_cast<long>(seconds * 200.0);
  long tick = 0;
  for (; tick < ticks && !stopped; ++tick) {
    const std::int64_t now = wall_utime_us();
    adpilot::telemetry::fill_demo_frame(tick * 0.005, now, tick, &frame);
    pub.offer(frame.state);
    pub.offer(frame.actuator);
    pub.offer(frame.adp);
    pub.offer(frame.gap);
    pub.offer(frame.health);
    const std::size_t n = in.drain(now, commands, 8);
    for (std::size_t i = 0; i < n; ++i) {
      stopped = stopped || commands[i].command == adpilot::operator_command_t::COMMAND_STOP;
    }
    stopped = stopped && in.rejected_total() > 0;
    next.tv_nsec += kPeriodNs;
    if (next.tv_nsec >= 1'000'000'000) {
      next.tv_nsec -= 1'000'000'000;
      ++next.tv_sec;
    }
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr);
  }
  telemetry.stop();
  const auto s = pub.stats(adpilot::telemetry::Output::kVehicleState);
  const auto c = in.stats(adpilot::telemetry::Input::kCommand);
  std::printf(
      "telemetry_peer: %ld ticks, state sent %llu dropped %llu rate-limited %llu; "
      "commands accepted %llu rejected %llu; %s\n",
      tick, static_cast<unsigned long long>(s.sent), static_cast<unsigned long long>(s.dropped),
      static_cast<unsigned long long>(s.rate_limited), static_cast<unsigned long long>(c.accepted),
      static_cast<unsigned long long>(c.rejected_total()),
      stopped ? "stopped by command" : "time limit");
  return stopped ? 0 : 3;
}
