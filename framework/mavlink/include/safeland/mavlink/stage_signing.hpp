#pragma once
/// Message signing as the stages that open a MAVLink link configure and report it (the live source,
/// the MAVLink sink): their parameters, declared once, the signing timestamp kept across runs, and
/// the counters for their stats files. Header only: the MAVLink library itself depends on neither the framework's parameter
/// table nor nlohmann-json; the stages using this header do.
#include <chrono>
#include <cstdint>
#include <exception>
#include <mutex>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>
#include <safeland/params.hpp>

#include "safeland/mavlink/codec.hpp"
#include "safeland/mavlink/link.hpp"
#include "safeland/mavlink/signing.hpp"

namespace safeland::mavlink {

struct SigningParams {
  std::string key_file;
  int link_id = 0;
  bool accept_unsigned = false;
  std::string timestamp_file;
};

/// `signing_key_file`, `signing_link_id`, `accept_unsigned`, `signing_timestamp_file`: include() it
/// into a stage's table.
inline const ParamTable<SigningParams>& signingParamTable() {
  using C = SigningParams;
  static const ParamTable<C> table = [] {
    ParamTable<C> t;
    t.path(&C::key_file, "signing_key_file", "MAVLink 2 signing: a file of 64 hex digits, the 32-byte secret key (chmod 600; the same for every stage on this endpoint); empty = no signing");
    t.add(&C::link_id, "signing_link_id", "", "with signing: the link id in our signatures").range(0, 255);
    t.add(&C::accept_unsigned, "accept_unsigned", "", "with signing: also act on unsigned (and MAVLink 1) frames; off = they are dropped and counted");
    t.path(&C::timestamp_file, "signing_timestamp_file",
           "with signing: keep the last signing timestamp in this file (written every 10 s and at the end) and never sign below "
           "it after a restart, as the specification asks of a computer whose clock may start in the past; empty = the clock only");
    return t;
  }();
  return table;
}

/// The link's signing options from the parameters; on a bad key file, false and `error` naming
/// the parameter and the file.
inline bool signingFromParams(const SigningParams& p, std::optional<SigningOptions>& out, std::string& error) {
  try {
    out = signingOptions(p.key_file, p.link_id, p.accept_unsigned);
    return true;
  } catch (const std::exception& e) {
    error = std::string("parameter 'signing_key_file': ") + e.what();
    return false;
  }
}

/// Keeps a link's signing timestamp across runs in `signing_timestamp_file`. The specification asks
/// that the timestamp be stored at least once a minute and that a restarted system never sign below
/// the stored one: a companion computer without a real-time clock boots with its clock in the past,
/// and its frames would be refused as replays. On the receiving side the stored timestamp is the
/// floor for streams not yet seen (Link::restoreSigningTimestamp): frames recorded before the
/// restart and played back are refused even when the clock restarts far behind. Thread-safe (the
/// sink stores from its sender thread).
class SigningTimestampKeeper {
 public:
  static constexpr std::chrono::seconds kStoreInterval{10};
  /// After a restart the link signs from the stored timestamp plus this margin (signing ticks): a run
  /// that crashed signed for up to kStoreInterval after its last store (its timestamps follow the
  /// clock, or go up by one per frame sent faster than that), and a peer drops any frame at or below
  /// what it has accepted. Two intervals cover that run's clock and up to 10^6 frames more.
  static constexpr std::uint64_t kRestartMarginTicks = 2 * kStoreInterval.count() * kSigningTicksPerSecond;

  /// The stored timestamp into the link (nothing to do for an empty path or without signing). False,
  /// with `error` naming the parameter and the file, when the file is there but unreadable or holds
  /// something else.
  bool start(const std::string& path, Link& link, std::string& error) {
    std::lock_guard<std::mutex> lock(mutex_);
    path_ = path;
    last_store_ = std::chrono::steady_clock::now();
    if (path_.empty()) return true;
    try {
      if (const auto stored = readSigningTimestampFile(path_)) {
        link.restoreSigningTimestamp(*stored);  // refuse frames from before it
        // Sign above what a crashed run may have signed after storing. The receiving floor stays
        // at the stored value: a peer whose clock agreed with ours is not refused for the margin.
        link.advanceSigningTimestamp(*stored + kRestartMarginTicks);
        loaded_ = *stored;
      }
    } catch (const std::exception& e) {
      error = std::string("parameter 'signing_timestamp_file': ") + e.what();
      return false;
    }
    return true;
  }

  /// Stores the link's timestamp when kStoreInterval has passed since the last store; call it often.
  void tick(const Link& link) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!path_.empty() && std::chrono::steady_clock::now() - last_store_ >= kStoreInterval) storeLocked(link);
  }

  /// Stores it now (at the end of a run). A failure is counted and kept, never thrown: a full disk
  /// must not stop the link; the stats file says so.
  void store(const Link& link) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!path_.empty()) storeLocked(link);
  }

  nlohmann::json statsJson() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return {{"file", path_}, {"loaded", loaded_}, {"stored", stored_}, {"stores", stores_}, {"store_failures", failures_},
            {"last_error", last_error_}};
  }

 private:
  void storeLocked(const Link& link) {
    last_store_ = std::chrono::steady_clock::now();
    const std::uint64_t timestamp = link.signingTimestamp();
    if (timestamp == 0 || timestamp == stored_) return;  // nothing signed yet, or nothing new
    try {
      writeSigningTimestampFile(path_, timestamp);
      stored_ = timestamp;
      ++stores_;
    } catch (const std::exception& e) {
      ++failures_;
      last_error_ = e.what();
    }
  }

  mutable std::mutex mutex_;
  std::string path_, last_error_;
  std::chrono::steady_clock::time_point last_store_{};
  std::uint64_t loaded_ = 0, stored_ = 0, stores_ = 0, failures_ = 0;
};

inline nlohmann::json signingStatsJson(bool signing_on, const ParserStats& s) {
  return {{"on", signing_on},
          {"verified", s.signed_verified},
          {"bad_signature", s.bad_signature},
          {"replayed", s.signature_replayed},
          {"unsigned_rejected", s.unsigned_rejected},
          {"signed_not_verified", s.signed_not_verified}};
}

}  // namespace safeland::mavlink
