#pragma once
/// Input sanity: what makes a whole frame untrustworthy (an input fault, so the runner holds), as
/// opposed to a region that is merely unknown (a depth gap, a textureless lawn), which is never
/// landable but is no fault. The runner applies inputFault() to every frame a source produces;
/// sources and stages may call the parts themselves.
#include <cstdint>
#include <string>
#include <vector>

#include <opencv2/core/mat.hpp>

#include "safeland/types.hpp"

namespace safeland {

/// Empty when the image can be looked at; else why not: nearly constant over the whole image (a lens
/// cap, an exposure failure, a dead sensor: standard deviation of the luminance below 2 grey levels
/// on an 8-pixel grid, finer for small images), or saturated (more than 98 % of that grid at or above 250, or at or below 5).
std::string imageFault(const cv::Mat& image);

/// Empty when `depth_m` is absent or has at least one usable pixel (finite and > 0); else why not.
/// A depth image the source attached with no usable pixel is a failed sensor, not empty ground.
std::string depthFault(const cv::Mat& depth_m);

/// Below this height above ground (Frame::altitudeM) inputFault judges no whole frame: the camera
/// sees a small, defocused patch that may well be uniform, a depth camera is inside its minimum
/// range, and the final metres of a descent are flown on the range finder.
inline constexpr double kFrameCheckMinAltitudeM = 2.0;

/// imageFault and depthFault of a frame, naming which failed ("image: ...", "depth: ..."); from
/// kFrameCheckMinAltitudeM up, or whenever the altitude is unknown.
std::string inputFault(const Frame& frame);

/// Empty when the bytes of an encoded image end as their format requires (JPEG: the end-of-image
/// marker FF D9; PNG: the IEND chunk); else why not. OpenCV decodes a truncated JPEG into an image
/// whose missing part is grey, without an error (libjpeg's warning is not passed on).
std::string encodedImageTruncation(const std::vector<std::uint8_t>& bytes);

/// The width and height an encoded image's header declares, read without decoding it (PNG: IHDR;
/// JPEG: the first start-of-frame marker; BMP: the info header), so that a source can refuse a
/// frame larger than a limit before a decoder allocates it. False for other formats or a header
/// that cannot be read (the decoder then decides, within OpenCV's own limits).
bool encodedImageSize(const std::vector<std::uint8_t>& bytes, std::int64_t& width, std::int64_t& height);

// ---- Stage outputs --------------------------------------------------------------------------------
// What a stage returns must be usable as its type promises; the runner applies these to every
// detector, zone filter, tracker and occupancy output, and to every decision. A stage whose output
// breaks them has failed this frame: its stream is invalid with the reason, and the decision holds
// (docs/reliability.md, "Stage outputs the runner refuses").

/// The fastest a tracked object on the ground can plausibly move, in m/s (360 km/h): a track above
/// it is a tracker fault (a bad association or a division by a tiny time step), not an object.
inline constexpr double kMaxPlausibleTrackSpeedMps = 100.0;

/// Empty when every zone is finite (pixel centre and radius, ground centre, diameter, area; radius,
/// diameter and area not negative) and its pixel centre lies inside the `cols` x `rows` image the
/// detector looked at (+-0.5 px; no check when cols or rows is 0); else why not, naming the zone.
std::string zonesFault(const ZoneList& zones, int cols, int rows);

/// Empty when every track's ground position and velocity are finite, or both are NaN together (a
/// tracker without height makes no metric claim), its speed is at most kMaxPlausibleTrackSpeedMps,
/// and its radius is not negative; else why not, naming the track. Infinite values are never accepted.
std::string tracksFault(const TrackList& tracks);

/// Empty when a valid result is consistent: rows x cols cells, freest_cell -1 or one of them, a
/// finite steering direction and a steering magnitude in 0..1; else why not. An invalid result
/// (valid = false) is not judged: it already says it knows nothing.
std::string occupancyFault(const OccupancyResult& occupancy);

/// Empty when a decision's setpoint is usable: the position of a position setpoint, the velocity of a
/// velocity setpoint and the yaw are finite; else why not.
std::string decisionFault(const Decision& decision);

}  // namespace safeland
