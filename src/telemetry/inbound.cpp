// The inbound side's telemetry-thread parts: subscriptions and decoding into the rings.
#include "adpilot/telemetry/inbound.hpp"
#include "for_each_lane.hpp"

#include <lcm/lcm.h>
#include <lcm/lcm-cpp.hpp>
#include <stdexcept>
#include <vector>

namespace adpilot::telemetry {

using detail::for_each_lane;

// One LCM handler per input channel. Decodes into a scratch message (no allocation: the types
// are fixed-size) and queues it. Subscribed through LCM's C API: LCM 1.3.1's C++ API has no
// lambda subscribe(), and its member-function subscribe() (LCMMHUntypedSubscription::cb_func)
// calls a null handler when built with GCC's -fsanitize=vptr (reproduced in a 10-line program),
// which would make our sanitizer builds useless.
struct Inbound::Receivers {
  template <class LaneT>
  struct Receiver {
    LaneT* lane = nullptr;
    typename LaneT::Message scratch{};

    static void dispatch(const lcm_recv_buf_t* rbuf, const char* /*channel*/, void* self) {
      static_cast<Receiver*>(self)->on_message(rbuf);
    }

    void on_message(const lcm_recv_buf_t* rbuf) {
      auto& c = lane->counters;
      if (scratch.decode(rbuf->data, 0, static_cast<int>(rbuf->data_size)) < 0) {
        c.rejected[static_cast<std::size_t>(Reject::kUndecodable)].fetch_add(
            1, std::memory_order_relaxed);
        return;
      }
      if (!lane->ring.push(scratch)) {
        c.rejected[static_cast<std::size_t>(Reject::kQueueFull)].fetch_add(
            1, std::memory_order_relaxed);
        return;
      }
      c.received.fetch_add(1, std::memory_order_relaxed);
    }
  };

  std::tuple<Receiver<Lane<adpilot::neighbours_t>>, Receiver<Lane<adpilot::operator_command_t>>,
             Receiver<Lane<adpilot::depth_t>>, Receiver<Lane<adpilot::leader_t>>>
      receivers;
  std::vector<lcm_subscription_t*> subscriptions;
};

Inbound::Inbound(const TelemetryConfig& config)
    : limits_(config.limits), receivers_(std::make_unique<Receivers>()) {
  if (const std::string e = validate(config); !e.empty()) {
    throw std::invalid_argument(e);
  }
  for_each_lane(lanes_, [&](auto& lane) {
    using Message = typename std::decay_t<decltype(lane)>::Message;
    const std::size_t i = index(InputOf<Message>::value);
    lane.channel = config.inputs[i];
    counters_[i] = &lane.counters;
    names_[i] = &lane.channel;
  });
  std::get<0>(receivers_->receivers).lane = &std::get<0>(lanes_);
  std::get<1>(receivers_->receivers).lane = &std::get<1>(lanes_);
  std::get<2>(receivers_->receivers).lane = &std::get<2>(lanes_);
  std::get<3>(receivers_->receivers).lane = &std::get<3>(lanes_);
}

Inbound::~Inbound() = default;

void Inbound::subscribe(lcm::LCM& lcm) {
  if (!receivers_->subscriptions.empty()) {
    return;
  }
  for_each_lane(receivers_->receivers, [&](auto& receiver) {
    using R = std::decay_t<decltype(receiver)>;
    lcm_subscription_t* s = lcm_subscribe(lcm.getUnderlyingLCM(), receiver.lane->channel.c_str(),
                                          &R::dispatch, &receiver);
    if (s == nullptr) {
      throw std::runtime_error("telemetry: cannot subscribe to " + receiver.lane->channel);
    }
    // LCM's own per-subscription queue (default 30, newest dropped when full) in front of ours.
    lcm_subscription_set_queue_capacity(s, static_cast<int>(kRingCapacity));
    receivers_->subscriptions.push_back(s);
  });
}

void Inbound::unsubscribe(lcm::LCM& lcm) {
  for (lcm_subscription_t* s : receivers_->subscriptions) {
    lcm_unsubscribe(lcm.getUnderlyingLCM(), s);
  }
  receivers_->subscriptions.clear();
}

std::uint64_t InputStats::rejected_total() const noexcept {
  std::uint64_t total = 0;
  for (const std::uint64_t n : rejected) {
    total += n;
  }
  return total;
}

InputStats Inbound::stats(Input channel) const noexcept {
  const Counters& c = *counters_[index(channel)];
  InputStats s;
  s.received = c.received.load(std::memory_order_relaxed);
  s.accepted = c.accepted.load(std::memory_order_relaxed);
  for (std::size_t i = 0; i < kRejectCount; ++i) {
    s.rejected[i] = c.rejected[i].load(std::memory_order_relaxed);
  }
  return s;
}

std::uint64_t Inbound::rejected_total() const noexcept {
  std::uint64_t total = 0;
  for (std::size_t i = 0; i < kInputCount; ++i) {
    total += stats(static_cast<Input>(i)).rejected_total();
  }
  return total;
}

const std::string& Inbound::channel_name(Input channel) const {
  return *names_[index(channel)];
}

}  // namespace adpilot::telemetry
