#include "blob_measurement.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Dense>
#include <opencv2/imgproc.hpp>

namespace safeland::motion {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;
// split_touching: how much too deep the mixed edge pixels of an upper body can be (m): the band
// between its top (1.7 m) and the upper-body cut (1.2 m) is 0.5 m; most edge pixels are within 0.3 m.
constexpr double kEdgeDepthErrorM = 0.3;
}  // namespace

bool BlobMeasurement::measureBlob(const BlobFrame& f, int label, const cv::Rect& box, Blob& blob) {
  const cv::Mat& fg = f.change.foreground();
  // A blob with no frame-to-frame change anywhere is not an object in motion: it is a ghost (ground
  // that an object covered when the background was learnt) or a stopped object. Compare this
  // frame with the compensated previous frame inside the blob only.
  const cv::Rect roi = (box + cv::Size(2, 2) - cv::Point(1, 1)) & cv::Rect(0, 0, fg.cols, fg.rows);
  cv::compare(labels_(roi), label, roi_mask_, cv::CMP_EQ);
  int changed = 0, area = 0;
  if (cfg_.ghost_motion_fraction > 0.0) {
    const cv::Matx33d shift(1, 0, -roi.x, 0, 1, -roi.y, 0, 0, 1);
    cv::warpPerspective(f.work.prev_bgr, roi_prev_, cv::Mat(shift * f.h_work), roi.size(), cv::INTER_LINEAR,
                        cv::BORDER_REPLICATE);
    cv::absdiff(f.work.bgr(roi), roi_prev_, roi_diff_);
    const double thr = 0.5 * cfg_.diff_threshold;
    for (int y = 0; y < roi.height; ++y) {
      const unsigned char* m = roi_mask_.ptr<unsigned char>(y);
      const cv::Vec3b* d = roi_diff_.ptr<cv::Vec3b>(y);
      for (int x = 0; x < roi.width; ++x) {
        if (!m[x]) continue;
        ++area;
        if (std::max({d[x][0], d[x][1], d[x][2]}) > thr) ++changed;
      }
    }
    if (changed < cfg_.ghost_motion_fraction * area) {
      // Absorb it into the background at once.
      f.change.absorb(f.work.bgr, roi, roi_mask_);
      return false;
    }
  }
  const double* c = centroids_.ptr<double>(label);
  prepareRoiDepth(f, roi);
  measureRegion(f, roi, cv::Mat(), Eigen::Vector2d(c[0], c[1]), blob);
  return true;
}

void BlobMeasurement::prepareRoiDepth(const BlobFrame& f, const cv::Rect& roi) {
  const cv::Mat& depth = f.depth;
  roi_depth_ok_ = false;
  if (depth.empty() || !std::isfinite(f.altitude_m)) return;
  // Depth of each working pixel (mean of its full-resolution block, noise averaged), then 3x3.
  roi_depth_.create(roi.size(), CV_32FC1);
  const int bx = std::max(1, static_cast<int>(std::lround(1.0 / f.work.scale_x)));
  const int by = std::max(1, static_cast<int>(std::lround(1.0 / f.work.scale_y)));
  double zsum = 0.0;
  int zn = 0;
  for (int y = 0; y < roi.height; ++y) {
    float* zr = roi_depth_.ptr<float>(y);
    const int fy0 = std::min(depth.rows - by, static_cast<int>((roi.y + y) / f.work.scale_y));
    for (int x = 0; x < roi.width; ++x) {
      const int fx0 = std::min(depth.cols - bx, static_cast<int>((roi.x + x) / f.work.scale_x));
      double acc = 0.0;
      int n = 0;
      for (int yy = 0; yy < by; ++yy) {
        const float* drow = depth.ptr<float>(fy0 + yy) + fx0;
        for (int xx = 0; xx < bx; ++xx)
          if (drow[xx] > 0.0f && std::isfinite(drow[xx])) {
            acc += drow[xx];
            ++n;
          }
      }
      zr[x] = n > 0 ? static_cast<float>(acc / n) : -1.0f;
      if (n > 0) {
        zsum += zr[x];
        ++zn;
      }
    }
  }
  if (zn < 0.3 * roi.area()) return;
  const float zfill = static_cast<float>(zsum / zn);
  for (int y = 0; y < roi.height; ++y) {
    float* zr = roi_depth_.ptr<float>(y);
    for (int x = 0; x < roi.width; ++x)
      if (zr[x] < 0.0f) zr[x] = zfill;
  }
  cv::blur(roi_depth_, roi_depth_, cv::Size(3, 3));
  roi_depth_ok_ = true;
}

void BlobMeasurement::measureRegion(const BlobFrame& f, const cv::Rect& roi, const cv::Mat& exclude,
                                    const Eigen::Vector2d& fallback_work, Blob& blob) {
  const CameraIntrinsics& k = f.k;
  const double altitude_m = f.altitude_m;
  const cv::Mat& fg = f.change.foreground();
  const cv::Mat& diff = f.change.difference();
  // Centre weighted by the background difference over the blob and a one-pixel band around it:
  // partly covered boundary pixels count partly, which makes the centre sub-pixel accurate. A part
  // of a split blob does not reach into its neighbours (`exclude`).
  cv::dilate(roi_mask_, roi_band_, cv::Mat());
  if (!exclude.empty()) roi_band_.setTo(0, exclude);
  const double lo = 0.5 * cfg_.diff_threshold, hi = 2.0 * cfg_.diff_threshold;
  double sw = 0.0, sx = 0.0, sy = 0.0;
  for (int y = 0; y < roi.height; ++y) {
    const unsigned char* m = roi_band_.ptr<unsigned char>(y);
    const float* d = diff.ptr<float>(roi.y + y) + roi.x;
    for (int x = 0; x < roi.width; ++x) {
      if (!m[x]) continue;
      const double w = std::clamp((d[x] - lo) / (hi - lo), 0.0, 1.0);
      sw += w;
      sx += w * x;
      sy += w * y;
    }
  }
  double cx = fallback_work.x(), cy = fallback_work.y();
  if (sw > 0.0) {
    cx = roi.x + sx / sw;
    cy = roi.y + sy / sw;
  }
  blob.center_px = Eigen::Vector2d((cx + 0.5) / f.work.scale_x - 0.5, (cy + 0.5) / f.work.scale_y - 0.5);
  if (f.lens.active()) {
    // The same weighted centre, of the pixels' plane positions (a lens bends the blob).
    double pw = 0.0, px = 0.0, py = 0.0;
    for (int y = 0; y < roi.height; ++y) {
      const unsigned char* m = roi_band_.ptr<unsigned char>(y);
      const float* d = diff.ptr<float>(roi.y + y) + roi.x;
      const float* plx = f.lens.planeX().ptr<float>(roi.y + y) + roi.x;
      const float* ply = f.lens.planeY().ptr<float>(roi.y + y) + roi.x;
      for (int x = 0; x < roi.width; ++x) {
        if (!m[x] || !std::isfinite(plx[x])) continue;
        const double w = std::clamp((d[x] - lo) / (hi - lo), 0.0, 1.0);
        pw += w;
        px += w * plx[x];
        py += w * ply[x];
      }
    }
    blob.center_px = pw > 0.0 ? Eigen::Vector2d(px / pw, py / pw) : f.lens.imageToPlane({blob.center_px.x(), blob.center_px.y()});
    // Noise shape: the local plane/image Jacobian from the maps (central differences, working px).
    const int xi = std::clamp(static_cast<int>(std::lround(cx)), 1, fg.cols - 2);
    const int yi = std::clamp(static_cast<int>(std::lround(cy)), 1, fg.rows - 2);
    Eigen::Matrix2d j;
    j << (f.lens.planeX().at<float>(yi, xi + 1) - f.lens.planeX().at<float>(yi, xi - 1)) * 0.5 * f.work.scale_x,
        (f.lens.planeX().at<float>(yi + 1, xi) - f.lens.planeX().at<float>(yi - 1, xi)) * 0.5 * f.work.scale_y,
        (f.lens.planeY().at<float>(yi, xi + 1) - f.lens.planeY().at<float>(yi, xi - 1)) * 0.5 * f.work.scale_x,
        (f.lens.planeY().at<float>(yi + 1, xi) - f.lens.planeY().at<float>(yi - 1, xi)) * 0.5 * f.work.scale_y;
    if (j.allFinite()) blob.meas_cov = j * j.transpose();
  }
  blob.range_m = kNaN;
  if (roi_depth_ok_) {
    // Objects stand up from the ground: their visible surface is nearer than the ground, so their
    // image is larger, leans away from the principal point and moves faster by H / z (and shows
    // parallax from a flying drone). Use the object's top (the pixels within top_band_m of its
    // nearest part: a roof, head and shoulders), whose ground projection c + (u - c) * z / H is
    // its footprint: side walls come into view and disappear as the object crosses the image and
    // would drag the centre, shadows lie on the ground beside it.
    const double cxw = (k.cx_px + 0.5) * f.work.scale_x - 0.5, cyw = (k.cy_px + 0.5) * f.work.scale_y - 0.5;
    {
      double z_top = 1e30;
      for (int y = 0; y < roi.height; ++y) {
        const unsigned char* m = roi_mask_.ptr<unsigned char>(y);
        const float* zr = roi_depth_.ptr<float>(y);
        for (int x = 0; x < roi.width; ++x)
          if (m[x]) z_top = std::min(z_top, static_cast<double>(zr[x]));
      }
      // A flat object (a marking on a trailer, a mat) has no top to speak of: use all of it.
      const double z_cut = z_top < altitude_m - 2.0 * cfg_.top_band_m ? z_top + cfg_.top_band_m : 1e30;
      double inv_sum = 0.0, gw = 0.0, gx = 0.0, gy = 0.0;
      int used = 0;
      for (int y = 0; y < roi.height; ++y) {
        const unsigned char* m = roi_band_.ptr<unsigned char>(y);
        const float* d = diff.ptr<float>(roi.y + y) + roi.x;
        const float* zr = roi_depth_.ptr<float>(y);
        const float* plx = f.lens.active() ? f.lens.planeX().ptr<float>(roi.y + y) + roi.x : nullptr;
        const float* ply = f.lens.active() ? f.lens.planeY().ptr<float>(roi.y + y) + roi.x : nullptr;
        for (int x = 0; x < roi.width; ++x) {
          if (!m[x] || zr[x] > z_cut) continue;
          const double w = std::clamp((d[x] - lo) / (hi - lo), 0.0, 1.0);
          if (w <= 0.0) continue;
          const double sc = std::min(1.0, zr[x] / altitude_m);
          if (plx) {
            // Lens: the same projection along the pixel's own ray (plane px, full resolution).
            if (!std::isfinite(plx[x])) continue;
            gx += w * (k.cx_px + (plx[x] - k.cx_px) * sc);
            gy += w * (k.cy_px + (ply[x] - k.cy_px) * sc);
          } else {
            gx += w * (cxw + (roi.x + x - cxw) * sc);
            gy += w * (cyw + (roi.y + y - cyw) * sc);
          }
          gw += w;
          inv_sum += 1.0 / zr[x];
          ++used;
        }
      }
      if (gw > 0.0 && used > 0) {
        blob.range_m = used / inv_sum;
        blob.center_px = f.lens.active() ? Eigen::Vector2d(gx / gw, gy / gw)
                               : Eigen::Vector2d((gx / gw + 0.5) / f.work.scale_x - 0.5, (gy / gw + 0.5) / f.work.scale_y - 0.5);
      }
    }
  }
}

bool BlobMeasurement::splitBlob(const BlobFrame& f, const cv::Rect& box, FrameDiagnostics& diag) {
  const CameraIntrinsics& k = f.k;
  const double altitude_m = f.altitude_m;
  const cv::Mat& fg = f.change.foreground();
  // People who walk together touch in the change mask (bodies leaning away from the image centre,
  // shadows, the closing) but their upper bodies stay apart: the blob pixels higher than
  // split_min_height_m above the ground form one component per person, and one per vehicle roof.
  // Each component of at least a quarter of a person's area (person_area_m2, measured at its own
  // range) becomes a part; every blob pixel goes to the nearest part. A car's roof is one
  // component, so a car alone is never cut; a person beside a car is split off it.
  if (!roi_depth_ok_ || f.lens.active() || !std::isfinite(altitude_m)) return false;
  const cv::Rect roi = (box + cv::Size(2, 2) - cv::Point(1, 1)) & cv::Rect(0, 0, fg.cols, fg.rows);
  cv::compare(roi_depth_, altitude_m - cfg_.split_min_height_m, roi_high_, cv::CMP_LT);
  cv::bitwise_and(roi_high_, roi_mask_, roi_high_);
  const int n = cv::connectedComponents(roi_high_, roi_labels_, 8, CV_32S);
  // Background + fewer than two upper bodies; split_touching may cut one upper body.
  if (n < (cfg_.split_touching ? 2 : 3)) return false;
  // Area of each component in m^2 at its own range: full-res px * (z / fx) * (z / fy).
  std::vector<double> z_sum(n, 0.0);
  std::vector<int> count(n, 0);
  for (int y = 0; y < roi.height; ++y) {
    const int* l = roi_labels_.ptr<int>(y);
    const float* zr = roi_depth_.ptr<float>(y);
    for (int x = 0; x < roi.width; ++x)
      if (l[x] > 0) {
        z_sum[l[x]] += zr[x];
        ++count[l[x]];
      }
  }
  std::vector<int> part_of(n, -1);
  int parts = 0;
  for (int c = 1; c < n; ++c) {
    if (count[c] == 0) continue;
    const double z = z_sum[c] / count[c];
    const double area_m2 = count[c] / (f.work.scale_x * f.work.scale_y) * (z / k.fx_px) * (z / k.fy_px);
    if (area_m2 >= 0.25 * cfg_.person_area_m2) part_of[c] = parts++;
  }
  // The part of every upper-body pixel (-1: none).
  roi_part_.create(roi.size(), CV_32SC1);
  for (int y = 0; y < roi.height; ++y) {
    const int* l = roi_labels_.ptr<int>(y);
    int* pp = roi_part_.ptr<int>(y);
    for (int x = 0; x < roi.width; ++x) pp[x] = l[x] > 0 ? part_of[l[x]] : -1;
  }
  // A blob cut by the image border does not show its objects' lengths: no cut by size or tracks.
  const bool blob_at_border = box.x <= 0 || box.y <= 0 || box.x + box.width >= fg.cols || box.y + box.height >= fg.rows;
  if (cfg_.split_touching && !blob_at_border) {
    const int whole_parts = parts;
    for (int c = 1; c < n; ++c)
      if (part_of[c] >= 0 && part_of[c] < whole_parts) splitTouching(f, roi, c, part_of[c], parts);
  }
  if (parts < 2) return false;
  // Up to 48 pixels of each part's upper body as its "seeds" (nearest-seed assignment = Voronoi
  // regions of the upper bodies, which follows their shapes, unlike the regions of their centres).
  std::vector<std::vector<cv::Point>> seeds(parts);
  for (int y = 0; y < roi.height; ++y) {
    const int* pp = roi_part_.ptr<int>(y);
    for (int x = 0; x < roi.width; ++x)
      if (pp[x] >= 0) seeds[pp[x]].emplace_back(x, y);
  }
  for (auto& sd : seeds)
    if (sd.size() > 48) {
      std::vector<cv::Point> sub;
      const double step = static_cast<double>(sd.size()) / 48.0;
      for (int j = 0; j < 48; ++j) sub.push_back(sd[static_cast<size_t>(j * step)]);
      sd.swap(sub);
    }
  roi_blob_ = roi_mask_.clone();
  roi_assign_.create(roi.size(), CV_8UC1);
  roi_assign_.setTo(255);
  for (int y = 0; y < roi.height; ++y) {
    const unsigned char* m = roi_blob_.ptr<unsigned char>(y);
    unsigned char* a = roi_assign_.ptr<unsigned char>(y);
    for (int x = 0; x < roi.width; ++x) {
      if (!m[x]) continue;
      int best = 0;
      long best_d2 = std::numeric_limits<long>::max();
      for (int p = 0; p < parts; ++p)
        for (const cv::Point& q : seeds[p]) {
          const long d2 = static_cast<long>(q.x - x) * (q.x - x) + static_cast<long>(q.y - y) * (q.y - y);
          if (d2 < best_d2) best_d2 = d2, best = p;
        }
      a[x] = static_cast<unsigned char>(std::min(best, 254));
    }
  }
  const double area_to_full = 1.0 / (f.work.scale_x * f.work.scale_y);
  for (int p = 0; p < parts && p < 255; ++p) {
    cv::compare(roi_assign_, p, roi_mask_, cv::CMP_EQ);
    const int area_work = cv::countNonZero(roi_mask_);
    if (area_work == 0) continue;
    cv::bitwise_xor(roi_blob_, roi_mask_, roi_exclude_);  // the other parts
    const cv::Rect pb = cv::boundingRect(roi_mask_) + roi.tl();
    const cv::Moments mo = cv::moments(roi_mask_, true);
    Blob b;
    measureRegion(f, roi, roi_exclude_, Eigen::Vector2d(roi.x + mo.m10 / mo.m00, roi.y + mo.m01 / mo.m00), b);
    b.box_px = {pb.x / f.work.scale_x - 0.5, pb.y / f.work.scale_y - 0.5, pb.width / f.work.scale_x, pb.height / f.work.scale_y};
    b.area_px = area_work * area_to_full;
    b.cut_x = pb.x <= 0 || pb.x + pb.width >= fg.cols;
    b.cut_y = pb.y <= 0 || pb.y + pb.height >= fg.rows;
    b.split = true;
    blobs_.push_back(b);
  }
  ++diag.split_blobs;
  return true;
}

void BlobMeasurement::splitTouching(const BlobFrame& f, const cv::Rect& roi, int label, int part, int& parts) {
  const CameraIntrinsics& k = f.k;
  const double altitude_m = f.altitude_m;
  const cv::Mat& fg = f.change.foreground();
  // People closer than about a body width (heads touching) form one upper-body component. Each of
  // its pixels is put on the ground plane with its own depth (as the centre in measureRegion): a
  // person's head and the side walls seen below it land inside the person's footprint, so one
  // person is a disc of diameter D = 2 sqrt(person_area_m2 / pi) there whatever the lean, and
  // people side by side are a row of such discs. Ground metres relative to the principal point.
  const double cxw = (k.cx_px + 0.5) * f.work.scale_x - 0.5, cyw = (k.cy_px + 0.5) * f.work.scale_y - 0.5;
  const double mx = altitude_m / k.fx_px, my = altitude_m / k.fy_px;
  std::vector<cv::Point>& pix = split_pixels_;  // reused across blobs and frames
  std::vector<cv::Point2f>& g = split_ground_m_;
  pix.clear();
  g.clear();
  const double px_area = 1.0 / (f.work.scale_x * f.work.scale_y);
  bool at_edge = false;  // cut by the roi (the blob's box) or the image: its shape is not the people's
  for (int y = 0; y < roi.height; ++y) {
    const int* l = roi_labels_.ptr<int>(y);
    const float* zr = roi_depth_.ptr<float>(y);
    for (int x = 0; x < roi.width; ++x) {
      if (l[x] != label) continue;
      const double sc = std::min(1.0, zr[x] / altitude_m);
      const double gx = ((cxw + (roi.x + x - cxw) * sc) + 0.5) / f.work.scale_x - 0.5;
      const double gy = ((cyw + (roi.y + y - cyw) * sc) + 0.5) / f.work.scale_y - 0.5;
      pix.emplace_back(x, y);
      g.emplace_back(static_cast<float>((gx - k.cx_px) * mx), static_cast<float>((gy - k.cy_px) * my));
      const int ix = roi.x + x, iy = roi.y + y;
      if (ix <= 0 || iy <= 0 || ix >= fg.cols - 1 || iy >= fg.rows - 1) at_edge = true;
    }
  }
  if (pix.size() < 8 || at_edge) return;
  // Spread along the component's long and short axes.
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  for (const cv::Point2f& q : g) mean += Eigen::Vector2d(q.x, q.y);
  mean /= static_cast<double>(g.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const cv::Point2f& q : g) {
    const Eigen::Vector2d d = Eigen::Vector2d(q.x, q.y) - mean;
    cov += d * d.transpose();
  }
  cov /= static_cast<double>(g.size());
  // The depth of an upper body's edge pixels is mixed with the ground behind them (block mean and
  // 3x3 blur at working resolution, over a head only about 6 working px across): up to about
  // kEdgeDepthErrorM too deep, which moves their ground point outwards by r / H times that, along
  // the radial direction. Remove that radial spread (a single walker 50 deg off axis measured 1.5-2.5
  // people without it).
  const double r_m = mean.norm();
  if (r_m > 1e-6) {
    const Eigen::Vector2d ur = mean / r_m;
    const double smear2 = std::pow(kEdgeDepthErrorM * r_m / altitude_m, 2.0);
    const double var_r = ur.dot(cov * ur);
    const double var_r_fixed = std::max(0.25 * var_r, var_r - smear2);
    const Eigen::Vector2d ut(-ur.y(), ur.x());
    const double var_t = ut.dot(cov * ut), cov_rt = ur.dot(cov * ut) * std::sqrt(var_r_fixed / std::max(var_r, 1e-12));
    Eigen::Matrix2d basis;
    basis << ur, ut;
    Eigen::Matrix2d c_rt;
    c_rt << var_r_fixed, cov_rt, cov_rt, var_t;
    cov = basis * c_rt * basis.transpose();
  }
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
  const double var_minor = std::max(0.0, eig.eigenvalues()(0)), var_major = std::max(0.0, eig.eigenvalues()(1));
  const Eigen::Vector2d axis = eig.eigenvectors().col(1);
  const double diameter_m = 2.0 * std::sqrt(cfg_.person_area_m2 / kPi);
  // n discs of diameter D in a row, touching: variance D^2 ((n^2 - 1) / 12 + 1 / 16) along the row.
  // One person gives n about 1.0 (1.3 with its walls on the footprint's rim), a pair 2.
  const double n_est = std::sqrt(std::max(0.0, 12.0 * (var_major / (diameter_m * diameter_m) - 1.0 / 16.0)) + 1.0);
  // A row of people is one body wide (one disc: 0.25 D, with its walls up to 0.35 D); a car roof
  // (1.8 m across, 0.52 m) is not, and is never cut.
  if (std::sqrt(var_minor) > 0.45 * diameter_m) return;
  const int n_people = static_cast<int>(std::lround(n_est));
  if (n_people < 2) return;
  // The tracks whose predicted ground point lies on this upper body (within a quarter diameter of
  // one of its points), each claimed by one upper body per frame.
  struct Seed {
    Eigen::Vector2d at;
    bool confirmed;
    int age;
  };
  std::vector<Seed> from_tracks;
  track_claimed_.resize(f.tracks.size(), 0);
  const double near2 = 0.0625 * diameter_m * diameter_m;
  for (size_t i = 0; i < f.tracks.size(); ++i) {
    if (track_claimed_[i]) continue;
    const Eigen::Vector2d p((f.tracks[i].x(0) - k.cx_px) * mx, (f.tracks[i].x(1) - k.cy_px) * my);
    if ((p - mean).norm() > std::sqrt(var_major) * 3.0 + diameter_m) continue;
    bool on = false;
    for (const cv::Point2f& q : g)
      if ((q.x - p.x()) * (q.x - p.x()) + (q.y - p.y()) * (q.y - p.y()) <= near2) {
        on = true;
        break;
      }
    if (!on) continue;
    from_tracks.push_back({p, f.tracks[i].confirmed, f.tracks[i].age_frames});
    track_claimed_[i] = 1;
  }
  std::vector<Eigen::Vector2d> seeds;
  const size_t k_tracks = std::min(from_tracks.size(), static_cast<size_t>(n_people));
  if (k_tracks >= 2 && n_est < k_tracks + 0.75) {
    // Seeded by the tracks (confirmed, then oldest first), as many as the size allows; not when
    // the body is much longer than those tracks' people (a cyclist, 3.6 diameters, holding two
    // tracks is not cut into two).
    std::stable_sort(from_tracks.begin(), from_tracks.end(), [](const Seed& a, const Seed& b) {
      return a.confirmed != b.confirmed ? a.confirmed : a.age > b.age;
    });
    for (size_t i = 0; i < k_tracks; ++i) seeds.push_back(from_tracks[i].at);
  } else if (n_people <= cfg_.split_max_people) {
    // By size: n people one diameter apart along the long axis.
    for (int i = 0; i < n_people; ++i) seeds.push_back(mean + (i - 0.5 * (n_people - 1)) * diameter_m * axis);
  } else {
    return;
  }
  // k-means (OpenCV) on the ground points from the nearest-seed labels; parts smaller than a
  // quarter of a person (the rule for a whole upper body) undo the cut.
  const int kk = static_cast<int>(seeds.size());
  const int np = static_cast<int>(g.size());
  km_points_ = cv::Mat(np, 2, CV_32F, g.data()).clone();
  km_labels_.create(np, 1, CV_32S);
  std::vector<int> count(kk, 0);
  for (int i = 0; i < np; ++i) {
    int best = 0;
    double best_d2 = 1e300;
    for (int s = 0; s < kk; ++s) {
      const double d2 = (Eigen::Vector2d(g[i].x, g[i].y) - seeds[s]).squaredNorm();
      if (d2 < best_d2) best_d2 = d2, best = s;
    }
    km_labels_.at<int>(i) = best;
    ++count[best];
  }
  for (int s = 0; s < kk; ++s)
    if (count[s] == 0) return;  // a seed with no pixel: the tracks do not describe this body
  cv::kmeans(km_points_, kk, km_labels_, cv::TermCriteria(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 10, 1e-4), 1,
             cv::KMEANS_USE_INITIAL_LABELS, km_centers_);
  std::vector<double> part_area(kk, 0.0);
  for (int i = 0; i < np; ++i) {
    const float z = roi_depth_.at<float>(pix[i].y, pix[i].x);
    part_area[km_labels_.at<int>(i)] += px_area * (z / k.fx_px) * (z / k.fy_px);
  }
  for (int s = 0; s < kk; ++s)
    if (part_area[s] < 0.25 * cfg_.person_area_m2) return;
  // Cluster 0 keeps the component's part id, the others are new parts.
  std::vector<int> id(kk, part);
  for (int s = 1; s < kk; ++s) id[s] = parts++;
  for (int i = 0; i < np; ++i) roi_part_.at<int>(pix[i].y, pix[i].x) = id[km_labels_.at<int>(i)];
}

void BlobMeasurement::extract(const BlobFrame& f, FrameDiagnostics& diag) {
  const CameraIntrinsics& k = f.k;
  const double altitude_m = f.altitude_m;
  const cv::Mat& fg = f.change.foreground();
  blobs_.clear();
  track_claimed_.assign(f.tracks.size(), 0);
  // Grana's block-based algorithm: the same labels, statistics and centroids as the default
  // (Spaghetti) in OpenCV 4.6, about 3x faster with statistics (tested in motion_tracker_test).
  const int n = cv::connectedComponentsWithStats(fg, labels_, stats_, centroids_, 8, CV_32S, cv::CCL_GRANA);
  const double work_area = static_cast<double>(fg.rows) * fg.cols;
  const double area_to_full = 1.0 / (f.work.scale_x * f.work.scale_y);
  for (int i = 1; i < n; ++i) {
    const int* s = stats_.ptr<int>(i);
    const double area_work = s[cv::CC_STAT_AREA];
    if (area_work * area_to_full < cfg_.min_blob_area_px) continue;
    if (area_work > cfg_.max_blob_area_fraction * work_area) continue;
    const cv::Rect box(s[cv::CC_STAT_LEFT], s[cv::CC_STAT_TOP], s[cv::CC_STAT_WIDTH], s[cv::CC_STAT_HEIGHT]);
    Blob b;
    if (!measureBlob(f, i, box, b)) {
      ++diag.ghosts;
      continue;
    }
    if (cfg_.split_people && splitBlob(f, box, diag)) continue;  // its parts are in blobs_
    b.box_px.x_px = box.x / f.work.scale_x - 0.5;
    b.box_px.y_px = box.y / f.work.scale_y - 0.5;
    b.box_px.width_px = box.width / f.work.scale_x;
    b.box_px.height_px = box.height / f.work.scale_y;
    b.area_px = area_work * area_to_full;
    b.cut_x = box.x <= 0 || box.x + box.width >= fg.cols;
    b.cut_y = box.y <= 0 || box.y + box.height >= fg.rows;
    if (std::isfinite(altitude_m) && !std::isfinite(b.range_m) && cfg_.object_height_m > 0.0) {
      // Without depth: the same projection with an assumed object height.
      const double s = std::clamp((altitude_m - cfg_.object_height_m) / altitude_m, 0.3, 1.0);
      b.center_px.x() = k.cx_px + (b.center_px.x() - k.cx_px) * s;
      b.center_px.y() = k.cy_px + (b.center_px.y() - k.cy_px) * s;
    }
    blobs_.push_back(b);
  }
  diag.blobs = static_cast<int>(blobs_.size());
}

}  // namespace safeland::motion
