#pragma once
/// The moving objects the mission considers: this frame's usable tracks plus those the tracker lost
/// recently (it loses objects, e.g. while the view zooms during the descent), coasted on with their
/// last velocity and a growing velocity sigma, and forgotten after track_memory_s.
#include <vector>

#include <safeland/types.hpp>

#include "mission_params.hpp"

namespace safeland::decision {

class TrackMemory {
 public:
  /// Takes this frame's tracks (null: none): confirmed ones or those at least track_min_age_frames
  /// old, with finite position and velocity; then appends the remembered ones not seen this frame.
  void update(const TrackList* tracks, double now_s, const MissionParams& params);
  /// The tracks of the last update (a reused buffer: valid until the next update).
  const TrackList& tracks() const { return tracks_; }
  void clear();

 private:
  struct RememberedTrack {
    Track track;
    double seen_s = 0.0;
  };
  TrackList tracks_;
  std::vector<RememberedTrack> memory_;
};

}  // namespace safeland::decision
