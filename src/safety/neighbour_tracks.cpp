// Neighbour tracks (see the header).
#include "adpilot/safety/neighbour_tracks.hpp"

#include <algorithm>

namespace adpilot::safety {

void NeighbourTracks::forget(std::int64_t now_us) noexcept {
  std::size_t kept = 0;
  for (std::size_t i = 0; i < count_; ++i) {
    if (now_us - tracks_[i].vehicle.utime_us <= config_.forget_after_us) {
      tracks_[kept++] = tracks_[i];
    } else {
      ++counters_.forgotten;
    }
  }
  count_ = kept;
}

void NeighbourTracks::merge(std::int32_t sender_id, std::int64_t list_utime_us,
                            const Neighbour* vehicles, std::size_t count) noexcept {
  ++counters_.lists;
  list_utime_us_ = std::max(list_utime_us_, list_utime_us);
  for (std::size_t j = 0; j < count; ++j) {
    const Neighbour& v = vehicles[j];
    std::size_t slot = count_;
    for (std::size_t i = 0; i < count_; ++i) {
      if (tracks_[i].sender_id == sender_id && tracks_[i].vehicle.vehicle_id == v.vehicle_id) {
        slot = i;
        break;
      }
    }
    if (slot < count_) {
      if (v.utime_us >= tracks_[slot].vehicle.utime_us) {  // never replace by an older one
        tracks_[slot].vehicle = v;
      }
      continue;
    }
    if (count_ == kMaxTracks) {
      forget(list_utime_us);
    }
    if (count_ == kMaxTracks) {
      ++counters_.overflows;
      overflowed_ = true;
      overflow_utime_us_ = list_utime_us;
      continue;
    }
    tracks_[count_].sender_id = sender_id;
    tracks_[count_].vehicle = v;
    ++count_;
  }
}

void NeighbourTracks::table(std::int64_t now_us, NeighbourTable& t) noexcept {
  forget(now_us);
  if (overflowed_ && now_us - overflow_utime_us_ > config_.forget_after_us) {
    overflowed_ = false;
  }
  t.count = 0;
  for (std::size_t i = 0; i < count_; ++i) {
    const Neighbour& v = tracks_[i].vehicle;
    std::size_t k = 0;
    while (k < t.count && t.vehicles[k].vehicle_id != v.vehicle_id) {
      ++k;
    }
    if (k < t.count) {
      if (v.utime_us > t.vehicles[k].utime_us) {
        t.vehicles[k] = v;  // the newest measurement of this vehicle, from any sender
      }
    } else if (t.count < kMaxNeighbours) {
      t.vehicles[t.count++] = v;
    } else {
      overflowed_ = true;  // more vehicles than the gap checker's table holds
      overflow_utime_us_ = now_us;
    }
  }
  t.list_utime_us = overflowed_ ? 0 : list_utime_us_;
}

}  // namespace adpilot::safety
