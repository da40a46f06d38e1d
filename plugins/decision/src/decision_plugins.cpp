/// The three decision plugins: the same mission state machine with three clearance rules.
///   safeland.decision.eta_gap             the paper's |T_x - T_d| > clearance_s rule
///   safeland.decision.occupancy_interval  predicted occupancy intervals must be disjoint
///   safeland.decision.reactive            descend while free, pause, give up after a timeout
#include <memory>
#include <vector>

#include <safeland/plugin.hpp>

#include "clearance_rules.hpp"
#include "decision_params.hpp"
#include "mission.hpp"

namespace safeland::decision {
namespace {

/// Common part of the three stages: a MissionController built at configure().
class MissionDecision : public DecisionStage {
 public:
  Status decide(const DecisionInputs& inputs, Decision& decision) override {
    if (!mission_) return Status::error("decision stage used before configure()");
    mission_->decide(inputs, decision);
    return Status::ok();
  }
  void reset() override {
    if (mission_) mission_->reset();
  }

 protected:
  std::unique_ptr<MissionController> mission_;
};

class EtaGapDecision final : public MissionDecision {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kDecision, "safeland.decision.eta_gap",
                                    "the paper's rule: land when |T_x - T_d| > clearance_s for every approaching object",
                                    etaGapParamTable().specs());
  }
  Status configure(const Params& p) override {
    const EtaGapConfig c = etaGapParamTable().read(p);
    mission_ = std::make_unique<MissionController>(c.mission, std::make_unique<EtaGapRule>(c.rule, c.mission.drone));
    return Status::ok();
  }
};

class OccupancyIntervalDecision final : public MissionDecision {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kDecision, "safeland.decision.occupancy_interval",
                                    "land when every object's predicted occupancy interval is disjoint from the drone's descent",
                                    occupancyIntervalParamTable().specs());
  }
  Status configure(const Params& p) override {
    const OccupancyIntervalConfig c = occupancyIntervalParamTable().read(p);
    mission_ = std::make_unique<MissionController>(c.mission, std::make_unique<OccupancyIntervalRule>(c.rule, c.mission.drone));
    return Status::ok();
  }
};

class ReactiveDecision final : public MissionDecision {
 public:
  static StageDescriptor describe() {
    return StageDescriptor::forKind(StageKind::kDecision, "safeland.decision.reactive",
                                    "baseline: descend while no object is within zone radius + safety radius, pause otherwise, give up after a timeout",
                                    reactiveParamTable().specs());
  }
  Status configure(const Params& p) override {
    const ReactiveConfig c = reactiveParamTable().read(p);
    mission_ = std::make_unique<MissionController>(c.mission, std::make_unique<ReactiveRule>(c.rule));
    return Status::ok();
  }
};

}  // namespace
}  // namespace safeland::decision

SAFELAND_PLUGIN(safeland::decision::EtaGapDecision, safeland::decision::OccupancyIntervalDecision,
                safeland::decision::ReactiveDecision)
