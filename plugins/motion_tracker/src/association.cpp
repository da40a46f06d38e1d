#include "association.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include <Eigen/Dense>

#include <safeland/camera_model.hpp>

#include "hungarian.hpp"

namespace safeland::motion {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
// Large finite cost for gated-out pairs: the assignment solver needs finite costs.
constexpr double kForbidden = 1e9;
// Blobs within this fraction of the first blob of a run keep a steady size.
constexpr double kSteadyAreaTolerance = 0.1;

// Counts the consecutive clean blobs of a track that keep the size of the run's first one (a blob
// cut by the image border ends the run, as does a frame without a blob: see associateAndUpdate).
void updateSteadyArea(KfTrack& t, const Blob& b) {
  if (b.touchesBorder()) {
    t.steady_area_frames = 0;
    return;
  }
  if (t.steady_area_frames > 0 && std::abs(b.area_px / t.steady_area_ref_px - 1.0) <= kSteadyAreaTolerance) {
    ++t.steady_area_frames;
    return;
  }
  t.steady_area_frames = 1;
  t.steady_area_ref_px = b.area_px;
}
}  // namespace

void TrackSet::propagate(const cv::Matx33d& h, double dt_s, double px_per_m, const Lens& lens) {
  const double accel = std::isfinite(px_per_m) ? cfg_.accel_sigma_mps2 * px_per_m : cfg_.accel_sigma_px_per_s2;
  const double q = accel * accel;
  const double dt2 = dt_s * dt_s;
  Eigen::Matrix2d q_block;
  q_block << dt2 * dt2 / 4.0, dt2 * dt_s / 2.0, dt2 * dt_s / 2.0, dt2;
  Eigen::Matrix4d qm = Eigen::Matrix4d::Zero();
  for (int axis = 0; axis < 2; ++axis) {
    qm(axis, axis) = q * q_block(0, 0);
    qm(axis, axis + 2) = q * q_block(0, 1);
    qm(axis + 2, axis) = q * q_block(1, 0);
    qm(axis + 2, axis + 2) = q * q_block(1, 1);
  }
  Eigen::Matrix4d f = Eigen::Matrix4d::Identity();
  f(0, 2) = dt_s;
  f(1, 3) = dt_s;
  for (KfTrack& t : tracks_) {
    // Ego-motion: carry the state into the current image with the homography and its Jacobian.
    const double u = t.x(0), v = t.x(1);
    const double w = h(2, 0) * u + h(2, 1) * v + h(2, 2);
    double u2 = (h(0, 0) * u + h(0, 1) * v + h(0, 2)) / w;
    double v2 = (h(1, 0) * u + h(1, 1) * v + h(1, 2)) / w;
    Eigen::Matrix2d j;
    j << (h(0, 0) - u2 * h(2, 0)) / w, (h(0, 1) - u2 * h(2, 1)) / w, (h(1, 0) - v2 * h(2, 0)) / w,
        (h(1, 1) - v2 * h(2, 1)) / w;
    if (lens.active()) {
      // h maps image pixels: carry the plane-pixel state plane -> image -> h -> plane, Jacobian by
      // central differences (d = 0.5 plane px).
      auto warp = [&](const Eigen::Vector2d& p) {
        const Vec2 q = lens.planeToImage(p);
        const double wq = h(2, 0) * q.x + h(2, 1) * q.y + h(2, 2);
        return lens.imageToPlane({(h(0, 0) * q.x + h(0, 1) * q.y + h(0, 2)) / wq, (h(1, 0) * q.x + h(1, 1) * q.y + h(1, 2)) / wq});
      };
      const Eigen::Vector2d p0(u, v), p2 = warp(p0);
      Eigen::Matrix2d jl;
      for (int axis = 0; axis < 2; ++axis) {
        Eigen::Vector2d e = Eigen::Vector2d::Zero();
        e(axis) = 0.5;
        jl.col(axis) = warp(p0 + e) - warp(p0 - e);
      }
      if (p2.allFinite() && jl.allFinite()) {
        u2 = p2.x();
        v2 = p2.y();
        j = jl;
      } else {
        u2 = u;
        v2 = v;
        j.setIdentity();
      }
    }
    Eigen::Matrix4d a = Eigen::Matrix4d::Zero();
    a.topLeftCorner<2, 2>() = j;
    a.bottomRightCorner<2, 2>() = j;
    t.x.head<2>() = Eigen::Vector2d(u2, v2);
    t.x.tail<2>() = j * t.x.tail<2>();
    t.p = a * t.p * a.transpose();
    // The object's image size changes with the view (a descent zooms in): the smoothed area is
    // carried like the box, or the area test would call every blob of a descent unreliable.
    const double area_scale = std::abs(j.determinant());
    const double box_scale = std::sqrt(area_scale);
    t.width_px *= box_scale;
    t.height_px *= box_scale;
    t.area_px *= area_scale;
    t.steady_area_ref_px *= area_scale;
    // Constant velocity in the (compensated) image.
    t.x = f * t.x;
    t.p = f * t.p * f.transpose() + qm;
    t.matched_now = false;
    ++t.age_frames;
  }
}

void TrackSet::associateAndUpdate(const std::vector<Blob>& blobs, double px_per_m, const Lens& lens, int width_px,
                                  int height_px) {
  const int nt = static_cast<int>(tracks_.size());
  const int nb = static_cast<int>(blobs.size());
  const double r = cfg_.meas_sigma_px * cfg_.meas_sigma_px;
  std::vector<int> blob_to_track(nb, -1);
  const double v0 = std::isfinite(px_per_m) ? cfg_.init_velocity_sigma_mps * px_per_m
                                             : cfg_.init_velocity_sigma_px_per_s;
  if (nt > 0 && nb > 0) {
    cost_.assign(static_cast<size_t>(nt) * nb, kForbidden);
    for (int i = 0; i < nt; ++i) {
      Eigen::Matrix2d s = tracks_[i].p.topLeftCorner<2, 2>();
      s(0, 0) += r;
      s(1, 1) += r;
      const Eigen::Matrix2d s_inv = s.inverse();
      for (int k = 0; k < nb; ++k) {
        const Eigen::Vector2d y = blobs[k].center_px - tracks_[i].x.head<2>();
        // With a lens each blob has its own noise shape (Blob::meas_cov).
        const double d2 = lens.active() ? y.dot((tracks_[i].p.topLeftCorner<2, 2>() + r * blobs[k].meas_cov).inverse() * y)
                                : y.dot(s_inv * y);
        if (d2 <= cfg_.gate_chi2) cost_[static_cast<size_t>(i) * nb + k] = d2;
      }
    }
    const std::vector<int> assignment = solveAssignment(cost_, nt, nb);
    for (int i = 0; i < nt; ++i) {
      const int k = assignment[i];
      if (k < 0 || cost_[static_cast<size_t>(i) * nb + k] >= kForbidden) continue;
      blob_to_track[k] = i;
      KfTrack& t = tracks_[i];
      const Blob& b = blobs[k];
      // The track's area is smoothed slowly, so that a merge growing over a few frames still reads
      // as one. A blob that shrank below what the area test accepts and then kept its size (a ghost
      // or a merged neighbour has come off) is the object alone: the track takes its area at once
      // instead of trusting nothing for the 13 frames the smoothing would need.
      updateSteadyArea(t, b);
      if (cfg_.area_settle_frames > 0 && t.steady_area_frames >= cfg_.area_settle_frames &&
          b.area_px * cfg_.max_area_change < t.area_px)
        t.area_px = b.area_px;
      const double area_ratio = t.area_px > 0.0 ? b.area_px / t.area_px : 1.0;
      const bool size_jump = area_ratio > cfg_.max_area_change || area_ratio < 1.0 / cfg_.max_area_change;
      // A blob cut by the image border, or one whose size jumps (a merge, a split, a ghost still
      // attached), has a biased centre: keep the track alive on it but trust it little along the
      // biased axes. A blob cut by one pair of borders only is biased along that axis alone (its
      // other axis is measured as well as a clean blob's); a size jump, a cut on both axes or any
      // cut through a lens (whose plane axes are not the image's) biases both.
      int biased = (b.cut_x ? kAxisX : 0) | (b.cut_y ? kAxisY : 0);
      if (size_jump || (lens.active() && biased != 0)) biased = kBothAxes;
      // A confirmed track keeps its velocity through a biased stretch (it coasts on the inflated
      // measurement noise); a tentative one re-learns it, axis by axis, from clean views only: on
      // the first clean view after a biased stretch that axis's velocity starts afresh. A wide
      // velocity prior also keeps the gate open for the jump of the centre when a merged blob
      // separates.
      const int forget_velocity = t.confirmed ? 0 : (biased | t.biased_axes);
      t.biased_axes = biased;
      for (int axis = 0; axis < 2; ++axis) {
        if (!(forget_velocity & (1 << axis))) continue;
        t.p.row(2 + axis).setZero();
        t.p.col(2 + axis).setZero();
        t.p(2 + axis, 2 + axis) = v0 * v0;
      }
      const double biased_r = r * (cfg_.unreliable_noise_factor * cfg_.unreliable_noise_factor);
      Eigen::Matrix<double, 2, 4> hm = Eigen::Matrix<double, 2, 4>::Zero();
      hm(0, 0) = 1.0;
      hm(1, 1) = 1.0;
      Eigen::Matrix2d rm = Eigen::Matrix2d::Zero();
      if (lens.active()) {
        rm = (biased ? biased_r : r) * b.meas_cov;
      } else {
        rm(0, 0) = biased & kAxisX ? biased_r : r;
        rm(1, 1) = biased & kAxisY ? biased_r : r;
      }
      const Eigen::Matrix2d s = t.p.topLeftCorner<2, 2>() + rm;
      const Eigen::Matrix<double, 4, 2> gain = t.p * hm.transpose() * s.inverse();
      t.x += gain * (b.center_px - t.x.head<2>());
      const Eigen::Matrix4d ikh = Eigen::Matrix4d::Identity() - gain * hm;
      t.p = ikh * t.p * ikh.transpose() + gain * rm * gain.transpose();
      t.area_px = t.area_px > 0.0 ? 0.9 * t.area_px + 0.1 * b.area_px : b.area_px;  // slow: a merge grows gradually
      t.width_px = 0.5 * t.width_px + 0.5 * blobs[k].box_px.width_px;
      t.height_px = 0.5 * t.height_px + 0.5 * blobs[k].box_px.height_px;
      t.last_box_px = blobs[k].box_px;
      if (std::isfinite(b.range_m)) t.range_m = std::isfinite(t.range_m) ? 0.8 * t.range_m + 0.2 * b.range_m : b.range_m;
      t.matched_now = true;
      t.hits = biased == kBothAxes ? 0 : t.hits + 1;  // confirmation needs consecutive views, clean on an axis at least
      t.misses = 0;
    }
  }
  // Birth/death with hysteresis, confirmation only for objects that really move.
  const double min_speed = std::isfinite(px_per_m) ? cfg_.min_speed_mps * px_per_m : cfg_.min_speed_px_per_s;
  const double margin_x = 0.1 * width_px, margin_y = 0.1 * height_px;
  std::vector<KfTrack> kept;
  kept.reserve(tracks_.size() + blobs.size());
  for (KfTrack& t : tracks_) {
    if (!t.matched_now) {
      ++t.misses;
      t.steady_area_frames = 0;
    }
    Vec2 at{t.x(0), t.x(1)};
    if (lens.active()) at = lens.planeToImage(t.x.head<2>());  // the border is in the image
    const bool outside = !(at.x >= -margin_x && at.y >= -margin_y && at.x <= width_px + margin_x &&
                           at.y <= height_px + margin_y);
    const int allowed = t.confirmed ? cfg_.max_misses : cfg_.tentative_max_misses;
    if (outside || t.misses > allowed) continue;
    if (!t.confirmed && t.hits >= cfg_.confirm_hits) {
      // The whole velocity, or while the blob is cut by one pair of borders the speed along the
      // axis it measures.
      double speed = t.x.tail<2>().norm();
      double sigma = std::sqrt(std::max(t.p(2, 2), t.p(3, 3)));
      if (t.biased_axes == kAxisX || t.biased_axes == kAxisY) {
        const int measured = t.biased_axes == kAxisX ? 3 : 2;  // the state's vy or vx
        speed = std::abs(t.x(measured));
        sigma = std::sqrt(t.p(measured, measured));
      }
      if (speed >= min_speed && speed > 2.0 * sigma) t.confirmed = true;
    }
    kept.push_back(std::move(t));
  }
  for (int k = 0; k < nb; ++k) {
    if (blob_to_track[k] >= 0) continue;
    KfTrack t;
    t.id = next_id_++;
    t.x << blobs[k].center_px, 0.0, 0.0;
    t.p = Eigen::Vector4d(r, r, v0 * v0, v0 * v0).asDiagonal();
    if (lens.active()) t.p.topLeftCorner<2, 2>() = r * blobs[k].meas_cov;
    t.width_px = blobs[k].box_px.width_px;
    t.height_px = blobs[k].box_px.height_px;
    t.last_box_px = blobs[k].box_px;
    t.area_px = blobs[k].area_px;
    updateSteadyArea(t, blobs[k]);
    t.range_m = blobs[k].range_m;
    t.matched_now = true;
    t.hits = 1;
    t.age_frames = 1;
    kept.push_back(std::move(t));
  }
  tracks_.swap(kept);
}

void TrackSet::publish(const Frame& frame, double altitude_m, const Lens& lens, TrackList& tracks) const {
  const bool metric = std::isfinite(altitude_m);
  const CameraModel cam(frame.intrinsics);
  const double yaw = frame.vehicle.valid ? frame.vehicle.yaw_rad : 0.0;
  for (const KfTrack& t : tracks_) {
    if (!t.confirmed && !cfg_.publish_tentative) continue;
    Track out;
    out.id = t.id;
    out.center_px = {t.x(0), t.x(1)};
    out.velocity_px_per_s = {t.x(2), t.x(3)};
    if (lens.active()) {
      // Image pixels out (boxes, overlays); the state is in plane pixels.
      out.center_px = lens.planeToImage(t.x.head<2>());
      Eigen::Matrix2d j;
      if (lens.planeToImageJacobian(t.x.head<2>(), j)) {
        const Eigen::Vector2d vi = j * t.x.tail<2>();
        out.velocity_px_per_s = {vi.x(), vi.y()};
      } else {
        out.velocity_px_per_s = {kNaN, kNaN};
      }
    }
    if (t.matched_now) {
      out.box_px = t.last_box_px;
    } else {
      out.box_px = {out.center_px.x - 0.5 * t.width_px, out.center_px.y - 0.5 * t.height_px, t.width_px, t.height_px};
    }
    out.age_frames = t.age_frames;
    out.confirmed = t.confirmed;
    const double sigma_px = std::sqrt(std::max(t.p(2, 2), t.p(3, 3)));
    if (metric) {
      // The track lives on the ground plane (see BlobMeasurement::extract): metres from H / f (Eq. 2), which
      // with a lens holds in plane pixels across the whole image.
      const double mx = altitude_m / frame.intrinsics.fx_px, my = altitude_m / frame.intrinsics.fy_px;
      out.center_ground_m = cam.pixelToGround(out.center_px, altitude_m, frame.vehicle);
      out.velocity_mps = CameraModel::cameraToGroundAxes({t.x(2) * mx, t.x(3) * my}, yaw);
      out.speed_mps = std::hypot(out.velocity_mps.x, out.velocity_mps.y);
      out.velocity_sigma_mps = sigma_px * std::max(mx, my);
      // The box is the image silhouette, seen at the object's own range.
      const double z = std::isfinite(t.range_m) ? t.range_m : altitude_m - cfg_.object_height_m;
      const double zx = z / frame.intrinsics.fx_px, zy = z / frame.intrinsics.fy_px;
      out.radius_m = 0.5 * std::max(out.box_px.width_px * zx, out.box_px.height_px * zy);
      if (lens.active()) {
        // The box's corners along their own rays, at the object's range.
        const BoxPx& b = out.box_px;
        double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
        for (const Vec2 c : {Vec2{b.x_px, b.y_px}, Vec2{b.x_px + b.width_px, b.y_px}, Vec2{b.x_px, b.y_px + b.height_px},
                             Vec2{b.x_px + b.width_px, b.y_px + b.height_px}}) {
          const Vec2 g = cam.pixelToCameraGround(c, z);
          x0 = std::min(x0, g.x), x1 = std::max(x1, g.x), y0 = std::min(y0, g.y), y1 = std::max(y1, g.y);
        }
        out.radius_m = 0.5 * std::max(x1 - x0, y1 - y0);  // NaN if a corner has no ray
      }
    } else {
      // Pixel mode: no height, so no metric claim.
      out.center_ground_m = {kNaN, kNaN};
      out.velocity_mps = {kNaN, kNaN};
      out.speed_mps = kNaN;
      out.velocity_sigma_mps = kNaN;
      out.radius_m = kNaN;
    }
    tracks.push_back(out);
  }
}

}  // namespace safeland::motion
