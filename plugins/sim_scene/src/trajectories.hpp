#pragma once
/// Moving objects' trajectories: replayed DUT trajectory files (readDutCsv) and the pose of an
/// object at a time on its waypoint path or replayed samples (objectPoseAt, declared in
/// scenario.hpp).
#include <map>
#include <string>
#include <vector>

#include "scenario.hpp"

namespace safeland::sim::detail {

/// Reads a DUT filtered CSV (pedestrian: id,frame,label,x_est,y_est,vx_est,vy_est; vehicle:
/// id,frame,label,x_est,y_est,psi_est,vel_est) into per-id sample lists.
/// Throws ParseError naming `key` for a missing or malformed file.
std::map<int, std::vector<TrajectorySample>> readDutCsv(const std::string& path, double fps, Vec2 offset,
                                                        double time_offset_s, const std::string& key);

}  // namespace safeland::sim::detail
