// TIMESYNC offset estimation (timesync.hpp).
#include "safeland/mavlink/timesync.hpp"

#include <algorithm>
#include <cmath>

namespace safeland::mavlink {

TimeSync::Verdict TimeSync::addSample(std::int64_t sent_local_ns, std::int64_t remote_ns, std::int64_t received_local_ns) {
  if (received_local_ns < sent_local_ns || remote_ns <= 0) return Verdict::kBadTimes;
  ++counts_.samples;
  const std::int64_t rtt_ns = received_local_ns - sent_local_ns;
  const double rtt_s = static_cast<double>(rtt_ns) * 1e-9;
  counts_.last_rtt_s = rtt_s;
  if (counts_.min_rtt_s == 0.0 || rtt_s < counts_.min_rtt_s) counts_.min_rtt_s = rtt_s;
  if (rtt_s > options_.max_rtt_s) {
    ++counts_.rejected_rtt;
    return Verdict::kHighRtt;
  }
  // Midpoint without overflow: our clock when the remote read its own, if both legs took as long.
  const double sample_ns = static_cast<double>(remote_ns - (sent_local_ns + rtt_ns / 2));
  if (in_estimate_ >= static_cast<std::uint64_t>(options_.min_samples) &&
      std::abs(sample_ns - offset_ns_) > options_.max_deviation_s * 1e9) {
    ++counts_.rejected_deviation;
    if (++deviations_in_a_row_ >= options_.reset_after_deviations) {
      ++counts_.resets;
      in_estimate_ = 0;
      deviations_in_a_row_ = 0;
      return Verdict::kReset;
    }
    return Verdict::kHighDeviation;
  }
  deviations_in_a_row_ = 0;
  ++in_estimate_;
  ++counts_.accepted;
  const double gain = std::max(options_.alpha, 1.0 / static_cast<double>(in_estimate_));
  offset_ns_ = in_estimate_ == 1 ? sample_ns : offset_ns_ + gain * (sample_ns - offset_ns_);
  last_accepted_ns_ = received_local_ns;
  return Verdict::kAccepted;
}

TimeSyncStatus TimeSync::status(std::int64_t now_local_ns) const {
  TimeSyncStatus s = counts_;
  s.offset_ns = static_cast<std::int64_t>(std::llround(offset_ns_));
  if (counts_.samples == 0) s.reason = "no TIMESYNC answer from the autopilot yet";
  else if (in_estimate_ < static_cast<std::uint64_t>(options_.min_samples))
    s.reason = "TIMESYNC: " + std::to_string(in_estimate_) + " of " + std::to_string(options_.min_samples) +
               " samples with a round trip under " + std::to_string(static_cast<int>(options_.max_rtt_s * 1000)) +
               " ms (" + std::to_string(counts_.rejected_rtt) + " slower ones rejected)";
  else if (static_cast<double>(now_local_ns - last_accepted_ns_) * 1e-9 > options_.valid_for_s)
    s.reason = "TIMESYNC: no usable answer for more than " + std::to_string(static_cast<int>(options_.valid_for_s)) + " s";
  s.valid = s.reason.empty();
  if (in_estimate_ == 0) s.offset_ns = 0;
  return s;
}

std::optional<std::int64_t> TimeSync::toLocalNs(std::int64_t remote_ns, std::int64_t now_local_ns) const {
  if (!status(now_local_ns).valid) return std::nullopt;
  return remote_ns - static_cast<std::int64_t>(std::llround(offset_ns_));
}

void TimeSync::reset() { *this = TimeSync(options_); }

}  // namespace safeland::mavlink
