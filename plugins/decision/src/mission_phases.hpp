#pragma once
/// The mission's phases and every change between them, in one table (as PX4-Avoidance's safe
/// landing planner keeps its states): the mission's steps report what happened (a PhaseEvent) and
/// the table alone says which phase follows. README.md draws the same table for users.
#include <safeland/types.hpp>

namespace safeland::decision {

enum class Phase { kSearch, kSelect, kApproach, kWait, kDescend, kClimbBack, kRelocate, kLanded, kAbort };

/// What a step of the mission saw that moves it to another phase.
enum class PhaseEvent {
  kZoneFound,       ///< search: a candidate zone is in view
  kCandidateLost,   ///< select: too many consecutive misses
  kZoneConfirmed,   ///< select: confirm_frames hits
  kNotClear,        ///< approach/wait: the rule objects
  kClearAgain,      ///< wait: clear for clear_confirm_frames
  kArrivedClear,    ///< approach: above the spot and clear
  kDescentPaused,   ///< descend: the rule objects, hold the height
  kConflictLow,     ///< descend: the rule objects low down, climb back
  kClimbedBack,     ///< climb back: at conflict_climb_altitude_m
  kInputFault,      ///< descend/climb back: a faulty input (confirm the clearance again)
  kTouchdown,       ///< descend: at touchdown_altitude_m
  kSpotFailed,      ///< the spot failed (zone lost, waited too long, below occupied, rule gave up)
  kHighEnough,      ///< relocate: back at the search height
  kAbort,           ///< timeout, faults too long, too many relocations, rule gave up (give_up_aborts)
};

/// The phase that follows `from` on `event`; throws std::logic_error for a pair the table does not
/// hold (a bug in the mission, never an input problem).
Phase nextPhase(Phase from, PhaseEvent event);

/// Whether the table holds a row for (from, event).
bool hasTransition(Phase from, PhaseEvent event);

/// The state a phase is reported as.
MissionState toMissionState(Phase phase);

}  // namespace safeland::decision
