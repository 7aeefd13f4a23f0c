// adpilot telemetry-demo: publishes synthetic telemetry on every ADPILOT_* channel through the
// real telemetry publisher, to check lcm-spy (tools/spy), lcm-logger and the log tools
// (tools/lcm/lcm2csv, tools/lcm/plot) without a car.

#include <chrono>
#include <iostream>

#include "adpilot/args.hpp"
#include "adpilot/command.hpp"
#include "adpilot/runtime/loop_timer.hpp"
#include "adpilot/stop_signal.hpp"
#include "adpilot/telemetry/demo.hpp"
#include "adpilot/telemetry/telemetry.hpp"

namespace adpilot::cli {
namespace {

std::int64_t wall_utime_us() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

int run(const std::vector<std::string>& args) {
  ArgParser p("adpilot telemetry-demo", "[--url URL] [--rate-hz HZ] [--duration-s S]",
              "Publishes a synthetic drive (lane changes every 10 s, an ADP learner converging,\n"
              "gap margins, loop health) on the ADPILOT_* channels, offering every message at\n"
              "the loop rate; the publisher's per-channel rate limits decimate them. Ctrl-C\n"
              "stops it and prints the publisher's counters.");
  p.add_option("--url", "URL", "LCM URL (default udpm://239.255.76.67:7667?ttl=0)");
  p.add_option("--rate-hz", "HZ", "loop rate (default 100)");
  p.add_option("--duration-s", "S", "stop after S seconds (default: run until Ctrl-C)");
  if (!p.parse(args)) {
    return 0;
  }
  if (!p.positionals().empty()) {
    throw UsageError("unexpected argument '" + p.positionals()[0] + "'");
  }
  telemetry::TelemetryConfig config;
  config.url = p.value("--url").value_or(telemetry::kDefaultUrl);
  const double rate_hz =
      p.has("--rate-hz") ? parse_double("--rate-hz", *p.value("--rate-hz")) : 100.0;
  if (rate_hz <= 0.0 || rate_hz > 10000.0) {
    throw UsageError("--rate-hz must be in (0, 10000]");
  }
  const double duration_s =
      p.has("--duration-s") ? parse_double("--duration-s", *p.value("--duration-s")) : -1.0;

  telemetry::Telemetry t(config);
  std::string error;
  if (!t.start(&error)) {
    std::cerr << "adpilot telemetry-demo: error: " << error << "\n";
    return 1;
  }
  install_stop_signals();
  std::cout << "publishing on " << config.url << " at " << rate_hz << " Hz (Ctrl-C to stop)"
            << std::endl;

  runtime::PosixMonotonicClock clock;
  runtime::LoopTimer timer(clock, static_cast<std::int64_t>(1e9 / rate_hz));
  timer.start();
  telemetry::DemoFrame frame;
  auto& pub = t.publisher();
  for (long tick = 0; !stop_requested(); ++tick) {
    const double t_s = static_cast<double>(tick) / rate_hz;
    if (duration_s >= 0.0 && t_s >= duration_s) {
      break;
    }
    telemetry::fill_demo_frame(t_s, wall_utime_us(), tick, &frame);
    frame.health.telemetry_dropped_total = static_cast<std::int64_t>(pub.dropped_total());
    frame.health.inbound_rejected_total = static_cast<std::int64_t>(t.inbound().rejected_total());
    pub.offer(frame.state);
    pub.offer(frame.actuator);
    pub.offer(frame.adp);
    pub.offer(frame.gap);
    pub.offer(frame.health);
    timer.wait_next();
  }
  t.stop();
  for (std::size_t i = 0; i < telemetry::kOutputCount; ++i) {
    const auto channel = static_cast<telemetry::Output>(i);
    const auto s = pub.stats(channel);
    std::cout << pub.channel_name(channel) << ": offered " << s.offered << ", sent " << s.sent
              << ", rate-limited " << s.rate_limited << ", dropped " << s.dropped << ", errors "
              << s.errors << "\n";
  }
  return 0;
}

const Registration registration("telemetry-demo",
                                "publish synthetic telemetry on LCM (for lcm-spy and log tools)",
                                run);

}  // namespace
}  // namespace adpilot::cli
