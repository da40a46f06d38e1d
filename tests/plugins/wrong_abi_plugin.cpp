// A plugin stamped with another ABI version: the loader must refuse it.
#define SAFELAND_PLUGIN_ABI_VERSION 999
#include <safeland/plugin.hpp>

namespace {
class NeverLoaded final : public safeland::DetectorStage {
 public:
  static safeland::StageDescriptor describe() {
    return safeland::StageDescriptor::forKind(safeland::StageKind::kDetector, "safeland.detector.test_wrong_abi", "", {});
  }
  safeland::Status configure(const safeland::Params&) override { return safeland::Status::ok(); }
  safeland::Status detect(const safeland::Frame&, safeland::ZoneList&) override { return safeland::Status::ok(); }
};
}  // namespace

SAFELAND_PLUGIN(NeverLoaded)
