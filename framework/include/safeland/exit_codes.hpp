#pragma once
/// The exit codes of `safeland` and its tools (README, "Exit codes"): scripts and CI tell a run that
/// failed (runtime: a stage, a file being written) from one that never started (configuration: a
/// bad pipeline, option or input file). Tools of out-of-tree plugins should use the same.
namespace safeland {

inline constexpr int kExitOk = 0;
inline constexpr int kExitRuntime = 1;  ///< the run started and failed; what was written so far is kept
inline constexpr int kExitConfig = 2;   ///< nothing ran: a bad pipeline, option or input, named on stderr

}  // namespace safeland
