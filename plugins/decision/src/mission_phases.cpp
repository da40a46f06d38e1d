#include "mission_phases.hpp"

#include <stdexcept>
#include <string>

namespace safeland::decision {
namespace {

/// A set of phases, one bit per phase.
using PhaseSet = unsigned;
constexpr PhaseSet bit(Phase phase) { return 1u << static_cast<unsigned>(phase); }
constexpr PhaseSet kActive = bit(Phase::kSearch) | bit(Phase::kSelect) | bit(Phase::kApproach) | bit(Phase::kWait) |
                             bit(Phase::kDescend) | bit(Phase::kClimbBack) | bit(Phase::kRelocate);

struct Transition {
  PhaseSet from;
  PhaseEvent event;
  Phase to;
};

// Every phase change of the mission. landed and abort are final: no row leaves them.
constexpr Transition kTable[] = {
    {bit(Phase::kSearch), PhaseEvent::kZoneFound, Phase::kSelect},
    {bit(Phase::kSelect), PhaseEvent::kCandidateLost, Phase::kSearch},
    {bit(Phase::kSelect), PhaseEvent::kZoneConfirmed, Phase::kApproach},
    {bit(Phase::kApproach) | bit(Phase::kWait), PhaseEvent::kNotClear, Phase::kWait},
    {bit(Phase::kWait), PhaseEvent::kClearAgain, Phase::kApproach},
    {bit(Phase::kApproach), PhaseEvent::kArrivedClear, Phase::kDescend},
    {bit(Phase::kDescend), PhaseEvent::kDescentPaused, Phase::kWait},
    {bit(Phase::kDescend), PhaseEvent::kConflictLow, Phase::kClimbBack},
    {bit(Phase::kClimbBack), PhaseEvent::kClimbedBack, Phase::kWait},
    {bit(Phase::kDescend) | bit(Phase::kClimbBack), PhaseEvent::kInputFault, Phase::kWait},
    {bit(Phase::kDescend), PhaseEvent::kTouchdown, Phase::kLanded},
    {bit(Phase::kApproach) | bit(Phase::kWait) | bit(Phase::kDescend), PhaseEvent::kSpotFailed, Phase::kRelocate},
    {bit(Phase::kRelocate), PhaseEvent::kHighEnough, Phase::kSearch},
    {kActive, PhaseEvent::kAbort, Phase::kAbort},
};

const Transition* find(Phase from, PhaseEvent event) {
  for (const Transition& row : kTable)
    if (row.event == event && (row.from & bit(from))) return &row;
  return nullptr;
}

}  // namespace

bool hasTransition(Phase from, PhaseEvent event) { return find(from, event) != nullptr; }

Phase nextPhase(Phase from, PhaseEvent event) {
  if (const Transition* row = find(from, event)) return row->to;
  throw std::logic_error("mission: no phase transition from " + std::string(toString(toMissionState(from))) +
                         " on event " + std::to_string(static_cast<int>(event)));
}

MissionState toMissionState(Phase phase) {
  static constexpr MissionState kMap[] = {MissionState::kSearch,  MissionState::kSelect, MissionState::kApproach,
                                          MissionState::kWait,    MissionState::kDescend, MissionState::kClimb,
                                          MissionState::kRelocate, MissionState::kLanded, MissionState::kAbort};
  return kMap[static_cast<int>(phase)];
}

}  // namespace safeland::decision
