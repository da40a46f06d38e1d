#include "track_memory.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>

#include "ground_math.hpp"

namespace safeland::decision {

void TrackMemory::clear() {
  tracks_.clear();
  memory_.clear();
}

void TrackMemory::update(const TrackList* tracks, double now_s, const MissionParams& params) {
  tracks_.clear();
  if (tracks) {
    for (const Track& track : *tracks) {
      if (!track.confirmed && track.age_frames < params.track_min_age_frames) continue;
      if (!finite2(track.center_ground_m) || !finite2(track.velocity_mps)) continue;
      tracks_.push_back(track);
      Track& t = tracks_.back();
      if (!std::isfinite(t.radius_m) || t.radius_m < 0.0) t.radius_m = 0.0;
      if (!std::isfinite(t.velocity_sigma_mps)) t.velocity_sigma_mps = 0.0;
      auto it = std::find_if(memory_.begin(), memory_.end(),
                             [&](const RememberedTrack& m) { return m.track.id == t.id; });
      if (it == memory_.end())
        memory_.push_back({t, now_s});
      else
        *it = {t, now_s};
    }
  }
  // Coast the tracks that were not seen this frame; forget them after track_memory_s.
  const std::size_t seen = tracks_.size();
  for (auto it = memory_.begin(); it != memory_.end();) {
    const double age_s = now_s - it->seen_s;
    if (age_s > params.track_memory_s || age_s < 0.0) {
      it = memory_.erase(it);
      continue;
    }
    const bool current = std::any_of(tracks_.begin(), tracks_.begin() + static_cast<std::ptrdiff_t>(seen),
                                     [&](const Track& t) { return t.id == it->track.id; });
    if (!current) {
      Track coast = it->track;
      coast.center_ground_m.x += coast.velocity_mps.x * age_s;
      coast.center_ground_m.y += coast.velocity_mps.y * age_s;
      coast.velocity_sigma_mps += params.track_memory_sigma_growth_mps * age_s;
      tracks_.push_back(coast);
    }
    ++it;
  }
}

}  // namespace safeland::decision
