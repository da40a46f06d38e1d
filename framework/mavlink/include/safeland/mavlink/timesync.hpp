#pragma once
/// The clock offset between this computer and a remote MAVLink component (the autopilot), estimated
/// from TIMESYNC exchanges as MAVLink's time synchronisation protocol describes them: we send a
/// request (tc1 = 0, ts1 = our time in ns), the remote answers (tc1 = its time, ts1 mirrored), and
/// each answer gives one sample of offset = tc1 - (ts1 + t_received) / 2 and of the round trip
/// t_received - ts1. Pure arithmetic on the times given, so it is tested without sockets; the Link
/// runs the exchange (link.hpp, enableTimeSync()). See framework/mavlink/README.md, "TIMESYNC".
#include <cstdint>
#include <optional>
#include <string>

namespace safeland::mavlink {

struct TimeSyncOptions {
  /// Samples whose round trip is longer than this are not used: half the round trip bounds a
  /// sample's error (an asymmetric path), so a slow answer says little. PX4 uses 10 ms.
  double max_rtt_s = 0.010;
  /// Once valid, samples farther than this from the estimate are not used (PX4: 100 ms) ...
  double max_deviation_s = 0.100;
  /// ... and this many of them in a row restart the estimate: the remote clock jumped (a reboot).
  int reset_after_deviations = 5;
  /// Accepted samples before the estimate is used.
  int min_samples = 5;
  /// Filter gain: the mean of the first 1/alpha samples, then an exponential average with this gain
  /// (a time constant of 1/alpha samples: 2 s at 10 Hz with 0.05).
  double alpha = 0.05;
  /// Without an accepted sample for this long the estimate is no longer valid.
  double valid_for_s = 5.0;
};

struct TimeSyncStatus {
  bool valid = false;
  std::string reason;          ///< why the estimate is not valid (empty when valid)
  std::int64_t offset_ns = 0;  ///< remote clock minus ours, when there is an estimate
  std::uint64_t samples = 0;   ///< answers to our requests (ours by ts1, from the autopilot)
  std::uint64_t accepted = 0;  ///< of those, used by the filter
  std::uint64_t rejected_rtt = 0;        ///< round trip above max_rtt_s
  std::uint64_t rejected_deviation = 0;  ///< far from the estimate
  std::uint64_t resets = 0;              ///< estimate restarted after reset_after_deviations in a row
  double last_rtt_s = 0.0;               ///< round trip of the latest sample
  double min_rtt_s = 0.0;                ///< shortest round trip seen (0 before any)
  // Filled in by the Link:
  std::uint64_t requests_sent = 0;
  std::uint64_t requests_answered = 0;   ///< the remote's requests we answered (PX4 syncs to us too)
  std::uint64_t ignored = 0;             ///< answers not to our requests, or from another component
  std::uint64_t v1_answers = 0;          ///< answers broadcast (target 0): a remote with protocol v1
};

class TimeSync {
 public:
  explicit TimeSync(TimeSyncOptions options = {}) : options_(options) {}

  enum class Verdict { kAccepted, kHighRtt, kHighDeviation, kReset, kBadTimes };
  /// One answer: our send time (its ts1), the remote's time (its tc1), our receive time; ns.
  Verdict addSample(std::int64_t sent_local_ns, std::int64_t remote_ns, std::int64_t received_local_ns);
  /// The estimate at `now_local_ns` (valid: enough samples, the latest accepted not too old).
  TimeSyncStatus status(std::int64_t now_local_ns) const;
  /// A remote time on our clock (remote - offset), when the estimate is valid at `now_local_ns`.
  std::optional<std::int64_t> toLocalNs(std::int64_t remote_ns, std::int64_t now_local_ns) const;
  void reset();
  const TimeSyncOptions& options() const { return options_; }

 private:
  TimeSyncOptions options_;
  TimeSyncStatus counts_;
  double offset_ns_ = 0.0;
  std::uint64_t in_estimate_ = 0;  ///< samples in the current estimate (since the last reset)
  int deviations_in_a_row_ = 0;
  std::int64_t last_accepted_ns_ = 0;
};

}  // namespace safeland::mavlink
