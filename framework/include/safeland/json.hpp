#pragma once
/// JSON form of the value types (nlohmann::json), as written to frames.jsonl. Schema: docs/log-format.md.
#include <nlohmann/json.hpp>

#include "safeland/stage.hpp"

namespace safeland {

nlohmann::json toJson(const Vec2& v);
nlohmann::json toJson(const Vec3& v);
nlohmann::json toJson(const LandingZone& zone);
nlohmann::json toJson(const Track& track);
nlohmann::json toJson(const OccupancyResult& occupancy);
nlohmann::json toJson(const Decision& decision);
nlohmann::json toJson(const GroundTruth& truth);  ///< without the mask image
/// Frame metadata only (no pixels): sequence, time, size, altitude, intrinsics, vehicle.
nlohmann::json toJson(const Frame& frame);
nlohmann::json toJson(const ZoneList& zones);
nlohmann::json toJson(const TrackList& tracks);
/// One stream value of a record, by its type.
nlohmann::json toJson(const StreamView& stream);
/// One line of frames.jsonl.
nlohmann::json toJson(const FrameRecord& record);
nlohmann::json toJson(const RunSummary& summary);

}  // namespace safeland
