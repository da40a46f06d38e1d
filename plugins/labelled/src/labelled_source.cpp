// safeland.source.labelled: real nadir images with per-pixel class labels as a source with ground
// truth, so that `safeland compare` scores detectors on real data as it does on the simulator.
#include <algorithm>
#include <cmath>
#include <filesystem>

#include <fmt/format.h>
#include <opencv2/imgproc.hpp>

#include <safeland/camera_model.hpp>
#include <safeland/data_dir.hpp>
#include <safeland/image_io.hpp>
#include <safeland/labels.hpp>
#include <safeland/plugin.hpp>

namespace {

using namespace safeland;
namespace fs = std::filesystem;

// "<anything>/${data_dir}/rest" -> "<data dir>/rest" (the loader made the path absolute to the YAML's folder).
std::string withDataDir(const std::string& path, const std::string& data_dir) {
  const std::string key = "${data_dir}";
  const auto at = path.find(key);
  return at == std::string::npos ? path : data_dir + path.substr(at + key.size());
}

struct LabelledConfig {
  std::string images, image_suffix, labels, label_suffix, classes;
  double metres_per_px = 0.1, fx_px = 1000.0;
  double scale = 1.0;
};

/// The parameters, one line each (defaults: the members' initial values).
const ParamTable<LabelledConfig>& labelledParams() {
  using C = LabelledConfig;
  static const ParamTable<C> table = [] {
    ParamTable<C> t;
    t.path(&C::images, "images", "folder of images (${data_dir} = $SAFELAND_DATA_DIR or ../shared/data)");
    t.add(&C::image_suffix, "image_suffix", "", "only files whose name (without extension) ends with this are images; it is "
                                                "replaced by label_suffix to find the label file");
    t.path(&C::labels, "labels", "folder of label images; empty = the images folder");
    t.add(&C::label_suffix, "label_suffix", "", "see image_suffix; the label file may have any image extension");
    t.path(&C::classes, "classes", "class table YAML: encoding (id or rgb) and classes [{name, role, value | rgb}]");
    t.add(&C::metres_per_px, "metres_per_px", "m/px", "ground resolution of the images").range(1e-4, 100);
    t.add(&C::fx_px, "fx_px", "px", "focal length given to the frames; the height is metres_per_px / scale * fx_px").range(1, 1e6);
    t.add(&C::scale, "scale", "", "resample images and labels by this factor: the same ground seen from 1/scale times as high "
                                  "(pixel areas for the image; a pixel is free only when all it covers is, moving when any of it is)")
        .range(0.05, 1);
    return t;
  }();
  return table;
}

class LabelledSource final : public SourceStage {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(
        kKind, "safeland.source.labelled",
        "real nadir images with per-pixel class labels: frames and the ground truth (free mask, moving objects) they imply",
        labelledParams().specs());
  }

  Status configure(const Params& p) override {
    const std::string data_dir = sharedDataDir();
    c_ = labelledParams().read(p);
    const fs::path images = withDataDir(c_.images, data_dir);
    const fs::path labels = c_.labels.empty() ? images : fs::path(withDataDir(c_.labels, data_dir));
    const std::string classes = withDataDir(c_.classes, data_dir);
    if (images.empty() || !fs::is_directory(images)) return Status::invalidInput(fmt::format("labelled: parameter 'images': folder not found: '{}'", images.string()));
    if (!fs::is_directory(labels)) return Status::invalidInput(fmt::format("labelled: parameter 'labels': folder not found: '{}'", labels.string()));
    if (classes.empty()) return Status::invalidInput("labelled: parameter 'classes': no class table given");
    if (Status s = loadClassTable(classes, table_); !s.isOk()) return Status::invalidInput("labelled: " + s.message());
    const std::string &image_suffix = c_.image_suffix, &label_suffix = c_.label_suffix;
    static const std::vector<std::string> kExtensions = {".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff"};
    const auto isImage = [&](const fs::path& f) {
      std::string ext = f.extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return std::tolower(c); });
      return std::find(kExtensions.begin(), kExtensions.end(), ext) != kExtensions.end();
    };
    pairs_.clear();
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(images))
      if (e.is_regular_file() && isImage(e.path())) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    for (const auto& f : files) {
      const std::string stem = f.stem().string();
      if (stem.size() < image_suffix.size() || stem.compare(stem.size() - image_suffix.size(), image_suffix.size(), image_suffix) != 0)
        continue;
      const std::string label_stem = stem.substr(0, stem.size() - image_suffix.size()) + label_suffix;
      if (labels == images && label_stem == stem) continue;  // a label file in the same folder is no image
      fs::path label;
      for (const auto& ext : kExtensions)
        if (fs::exists(labels / (label_stem + ext))) label = labels / (label_stem + ext);
      if (label.empty()) return Status::invalidInput(fmt::format("labelled: no label file {}.* in {} for {}", label_stem, labels.string(), f.string()));
      pairs_.push_back({f.string(), label.string()});
    }
    if (pairs_.empty()) return Status::invalidInput(fmt::format("labelled: no image in {} (image_suffix '{}')", images.string(), image_suffix));
    reset();
    return Status::ok();
  }

  void reset() override { next_ = 0; }

  Status read(Frame& frame, GroundTruth& truth) override {
    if (next_ >= pairs_.size()) return Status::endOfStream();
    const auto& [image_path, label_path] = pairs_[next_];
    frame.sequence = static_cast<std::int64_t>(next_);
    frame.time_s = static_cast<double>(next_);  // one image per second: the images are unrelated
    ++next_;
    if (Status s = readImage(image_path, ImageReadMode::kColor, frame.image_bgr); !s.isOk()) return s;
    cv::Mat labels;
    if (Status s = readImage(label_path, table_.rgb ? ImageReadMode::kColor : ImageReadMode::kGrayscale, labels); !s.isOk())
      return Status::invalidInput(fmt::format("labels: {}", s.message()));
    if (labels.size() != frame.image_bgr.size())
      return Status::invalidInput(fmt::format("{}: labels are {}x{} but the image is {}x{}", label_path, labels.cols, labels.rows,
                                              frame.image_bgr.cols, frame.image_bgr.rows));
    // Seen from higher up (scale < 1): the frame's size, and the ground one of its pixels covers.
    const cv::Size size = c_.scale < 1.0 ? cv::Size(std::max(1, static_cast<int>(std::lround(labels.cols * c_.scale))),
                                                    std::max(1, static_cast<int>(std::lround(labels.rows * c_.scale))))
                                         : labels.size();
    const double metres_per_px = c_.metres_per_px * labels.cols / size.width;
    const double height_m = metres_per_px * c_.fx_px;
    frame.rangefinder_altitude_m = height_m;
    frame.depth_m.release();
    frame.vehicle = VehicleState{};
    frame.vehicle.valid = true;
    frame.vehicle.position_m = {0.0, 0.0, height_m};

    truth.valid = true;
    truth.height_m = height_m;
    truth.metres_per_px = metres_per_px;
    truth.touched_down = false;
    truth.objects.clear();
    truth.obstacles.clear();
    // Free: landable ground and roads (free of obstacles and objects, as the simulator's mask means).
    cv::Mat role(1, 256, CV_8UC1, cv::Scalar(static_cast<int>(LabelRole::kIgnore)));  // class index -> role
    for (std::size_t i = 0; i < table_.classes.size(); ++i) role.at<uchar>(static_cast<int>(i)) = static_cast<uchar>(table_.classes[i].role);
    cv::LUT(classIndex(labels, table_), role, role);
    truth.free_mask = (role == static_cast<int>(LabelRole::kLandable)) | (role == static_cast<int>(LabelRole::kRoad));
    cv::Mat moving = role == static_cast<int>(LabelRole::kMoving), ids, stats, centroids;
    if (size != labels.size()) {
      // Each new pixel averages the ground it covers. The masks are averaged as fractions (8-bit
      // averages round a sliver of a pixel away): free only when all of it is, moving when any is.
      cv::resize(frame.image_bgr, frame.image_bgr, size, 0, 0, cv::INTER_AREA);
      constexpr double kSliver = 1e-6;
      cv::Mat share;
      truth.free_mask.convertTo(share, CV_32F, 1.0 / 255.0);
      cv::resize(share, share, size, 0, 0, cv::INTER_AREA);
      truth.free_mask = share >= 1.0 - kSliver;
      moving.convertTo(share, CV_32F, 1.0 / 255.0);
      cv::resize(share, share, size, 0, 0, cv::INTER_AREA);
      moving = share > kSliver;
    }
    frame.intrinsics = makeIntrinsics(frame.image_bgr.cols, frame.image_bgr.rows, c_.fx_px);
    // Moving objects (people, cars, bicycles): one object per connected region, standing still.
    const int n = cv::connectedComponentsWithStats(moving, ids, stats, centroids, 8);
    for (int i = 1; i < n; ++i) {
      GroundTruthObject o;
      o.id = i;
      o.kind = "moving";
      o.center_px = {centroids.at<double>(i, 0), centroids.at<double>(i, 1)};
      o.box_px = {static_cast<double>(stats.at<int>(i, cv::CC_STAT_LEFT)), static_cast<double>(stats.at<int>(i, cv::CC_STAT_TOP)),
                  static_cast<double>(stats.at<int>(i, cv::CC_STAT_WIDTH)), static_cast<double>(stats.at<int>(i, cv::CC_STAT_HEIGHT))};
      o.position_m = CameraModel(frame.intrinsics).pixelToGround(o.center_px, height_m, frame.vehicle);
      o.radius_m = 0.5 * std::max(o.box_px.width_px, o.box_px.height_px) * metres_per_px;
      o.moving = true;
      truth.objects.push_back(o);
    }
    return Status::ok();
  }

 private:
  ClassTable table_;
  std::vector<std::pair<std::string, std::string>> pairs_;
  std::size_t next_ = 0;
  LabelledConfig c_;
};

}  // namespace

SAFELAND_PLUGIN(LabelledSource)
