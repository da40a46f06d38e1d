// A plugin library whose static constructor leaves a trace: when SAFELAND_TEST_MARKER_FILE is set,
// loading the library appends a line to that file (any code that runs at load time could do the
// same, or worse). The loader must not open it unless a pipeline names its type, nor when no stage of
// it is constructed (`safeland detect` builds no tracker: its stage is checked against the manifest).
#include <cstdlib>
#include <fstream>

#include <safeland/plugin.hpp>

namespace {

struct WritesAMarkerWhenLoaded {
  WritesAMarkerWhenLoaded() {
    if (const char* path = std::getenv("SAFELAND_TEST_MARKER_FILE")) std::ofstream(path, std::ios::app) << "opened\n";
  }
};
const WritesAMarkerWhenLoaded g_marker;

class MarkerDetector final : public safeland::DetectorStage {
 public:
  static safeland::StageDescriptor describe() {
    return safeland::StageDescriptor::forKind(kKind, "safeland.detector.test_marker",
                                              "no zones; its library writes a marker file when opened", {});
  }
  safeland::Status configure(const safeland::Params&) override { return safeland::Status::ok(); }
  safeland::Status detect(const safeland::Frame&, safeland::ZoneList&) override { return safeland::Status::ok(); }
};

/// A tracker with one parameter, so that a parameter error can come from the manifest's schema.
class MarkerTracker final : public safeland::TrackerStage {
 public:
  static safeland::StageDescriptor describe() {
    return safeland::StageDescriptor::forKind(
        kKind, "safeland.tracker.test_marker", "no tracks; its library writes a marker file when opened",
        {safeland::ParamSpec::real("gate_m", 2.5, "m", "unused: there to be checked").range(0.0, 10.0)});
  }
  safeland::Status configure(const safeland::Params&) override { return safeland::Status::ok(); }
  safeland::Status track(const safeland::Frame&, safeland::TrackList&) override { return safeland::Status::ok(); }
};

}  // namespace

SAFELAND_PLUGIN(MarkerDetector, MarkerTracker)
