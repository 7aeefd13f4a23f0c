// Neighbour tracks: the daemon's memory of the surrounding vehicles, merged from every V2V car
// and roadside unit that reports them, from which the gap checker's table (gap_checker.hpp) is
// built every tick.
//
// A track is one (sender, vehicle id) pair with its own measurement time, so no sender can
// overwrite or erase what another one reported. The decisions, all on the safe side:
// - Omission is not evidence of absence. A list that leaves a vehicle out — a roadside unit
//   that restarted and sends `count 0`, a spoofed empty list, a car that stopped sending — does
//   not remove its track: the track keeps its last measurement, turns stale after
//   gap.max_age_us (a stale slot is unsafe, inequalities (4) are not trusted for it) and is
//   forgotten only after gap.forget_after_us. A vehicle last seen in a gap therefore keeps the
//   lane change refused (or aborts it) until it is positively seen elsewhere or has aged out.
// - Positively seen elsewhere: per vehicle id the newest measurement of any sender is the one
//   the gap checker sees, so a fresh report of the same vehicle outside the gap clears it.
// - Who is there (the list time of the table) is the newest list of any sender.
// - The table is fixed-size: when a new track finds no free entry (after forgetting the aged
//   ones), the list is reported stale (every slot unsafe) until the overflow is forget_after_us
//   old — never a silently dropped vehicle.
// Real-time safe: no allocation, no exceptions, no I/O.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "adpilot/safety/gap_checker.hpp"

namespace adpilot::safety {

inline constexpr std::size_t kMaxTracks = 32;

struct TrackCounters {
  std::uint64_t lists = 0, overflows = 0, forgotten = 0;
};

class NeighbourTracks {
 public:
  // `config` must have passed validate(); its max_age_us and forget_after_us are used.
  explicit NeighbourTracks(const GapConfig& config) noexcept : config_(config) {}

  // One received list: the sender's id, its send time (list_utime_us, sender clock = epoch µs)
  // and `count` vehicles (each with its own measurement time).
  void merge(std::int32_t sender_id, std::int64_t list_utime_us, const Neighbour* vehicles,
             std::size_t count) noexcept;

  // Forgets tracks older than forget_after_us at now_us and fills `table` with the newest
  // measurement per vehicle id. `table.list_utime_us` is 0 (stale) after an overflow.
  void table(std::int64_t now_us, NeighbourTable& table) noexcept;

  std::size_t size() const noexcept { return count_; }
  const TrackCounters& counters() const noexcept { return counters_; }

 private:
  struct Track {
    std::int32_t sender_id = -1;
    Neighbour vehicle;
  };
  void forget(std::int64_t now_us) noexcept;

  GapConfig config_;
  std::array<Track, kMaxTracks> tracks_{};
  std::size_t count_ = 0;
  std::int64_t list_utime_us_ = 0;
  bool overflowed_ = false;
  std::int64_t overflow_utime_us_ = 0;
  TrackCounters counters_;
};

}  // namespace adpilot::safety
