#pragma once
/// MAVLink 2 message signing (https://mavlink.io/en/guide/message_signing.html): a signed frame
/// has incompatibility flag 0x01 and 13 more bytes after its checksum: the link id (1 byte), a
/// timestamp (6 bytes, little-endian, 10 us units since 2015-01-01 00:00 UTC) and the first 6 bytes
/// of SHA-256(secret key + the frame from its magic byte to the timestamp). SHA-256 is OpenSSL's.
/// See framework/mavlink/README.md ("Signing").
#include <algorithm>
#include <array>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <tuple>
#include <vector>

#include "safeland/mavlink/messages.hpp"

namespace safeland::mavlink {

/// The 32-byte secret both ends hold.
using SigningKey = std::array<std::uint8_t, 32>;

struct SigningOptions {
  SigningKey key{};
  /// Our link id in the signatures we send (the spec: normally the channel number).
  std::uint8_t link_id = 0;
  /// Deliver unsigned frames too (and MAVLink 1 frames, which cannot be signed). Off: they are
  /// counted (ParserStats::unsigned_rejected) and dropped, as an autopilot with signing on does.
  bool accept_unsigned = false;
  bool operator==(const SigningOptions& o) const {
    return key == o.key && link_id == o.link_id && accept_unsigned == o.accept_unsigned;
  }
  bool operator!=(const SigningOptions& o) const { return !(*this == o); }
};

/// The key from a passphrase: SHA-256 of its bytes, as Mission Planner, MAVProxy (`signing setup`)
/// and node-mavlink (`MavLinkPacketSignature.key`) derive it.
SigningKey signingKeyFromPassphrase(std::string_view passphrase);
/// The key from a file holding 64 hexadecimal digits (surrounding whitespace ignored; make one with
/// `printf %s PASSPHRASE | sha256sum | cut -c1-64 > key.hex`). Throws std::runtime_error naming the
/// file: missing or unreadable, readable by users other than its owner (a secret: chmod 600), or
/// not 64 hex digits (the message never prints the content).
SigningKey readSigningKeyFile(const std::string& path);

/// What the stages' parameters `signing_key_file`, `signing_link_id` and `accept_unsigned` give:
/// nothing when key_file is empty (no signing), else the key read by readSigningKeyFile (which
/// throws std::runtime_error naming the file).
std::optional<SigningOptions> signingOptions(const std::string& key_file, int link_id, bool accept_unsigned);

/// The signing timestamp a previous run stored in `path` (one decimal number, as
/// writeSigningTimestampFile writes it); nothing when the file does not exist (the first run).
/// Throws std::runtime_error naming the file when it cannot be read or holds anything else.
std::optional<std::uint64_t> readSigningTimestampFile(const std::string& path);

/// Stores `timestamp` in `path` so that a crash or power cut never leaves a half-written file: a
/// temporary file beside it, flushed to disk, renamed over it. Throws std::runtime_error naming the
/// file on failure.
void writeSigningTimestampFile(const std::string& path, std::uint64_t timestamp);

/// Signing timestamps count 10 us units.
constexpr std::uint64_t kSigningTicksPerSecond = 100000;

/// `t` as a signing timestamp: 10 us units since 2015-01-01 00:00:00 UTC (0 before it).
std::uint64_t signingTimestamp(std::chrono::system_clock::time_point t);

/// The 6 signature bytes of a signed frame whose first `length` bytes (magic to timestamp, i.e.
/// the whole frame but its last 6 bytes) are `frame`.
std::array<std::uint8_t, 6> frameSignature(const SigningKey& key, const std::uint8_t* frame, std::size_t length);

/// What a signed frame's last 13 bytes carry besides the signature itself.
struct VerifiedSignature {
  std::uint8_t link_id = 0;
  std::uint64_t timestamp = 0;  ///< 10 us units since 2015-01-01 00:00 UTC
};

/// The one check of a received signed frame's signature, for every reader (the stream parser, the
/// .tlog reader): `frame` is a whole signed MAVLink 2 frame of `length` bytes (magic to the end of
/// the signature; the caller has framed it and checked its checksum). Its link id and timestamp
/// when the 6 signature bytes are those `key` gives, nothing when not (another key, or altered) or
/// when `length` cannot hold a signature. The timestamp's replay rules are the caller's.
std::optional<VerifiedSignature> verifySignedFrame(const SigningKey& key, const std::uint8_t* frame, std::size_t length);

/// `message` as a signed MAVLink 2 frame with this link id and timestamp.
std::vector<std::uint8_t> encodeSigned(const Message& message, std::uint8_t seq, std::uint8_t sysid,
                                       std::uint8_t compid, const SigningOptions& signing,
                                       std::uint64_t timestamp);

/// Signs what one link sends: each frame's timestamp is the clock's, or one more than the previous
/// frame's when the clock has not moved on (or went back), as the spec requires.
class Signer {
 public:
  explicit Signer(SigningOptions options) : options_(options) {}
  std::vector<std::uint8_t> encode(const Message& message, std::uint8_t seq, std::uint8_t sysid, std::uint8_t compid,
                                   std::chrono::system_clock::time_point now = std::chrono::system_clock::now());
  std::uint64_t lastTimestamp() const { return last_timestamp_; }
  /// Never sign below `timestamp` again: the next frame's timestamp is at least one more. For the
  /// timestamp stored by the previous run (a companion computer without a real-time clock may boot
  /// with its clock in the past) and for the newest timestamp accepted from the peer, as the
  /// specification asks.
  void advanceTo(std::uint64_t timestamp) { last_timestamp_ = std::max(last_timestamp_, timestamp); }

 private:
  SigningOptions options_;
  std::uint64_t last_timestamp_ = 0;
};

/// The receiving side's timestamp rules, per stream (sysid, compid, link id): a frame must be newer
/// than the stream's last accepted one; a stream's first frame may be at most one minute older
/// than the local time (the larger of the clock, the stored timestamp and the newest timestamp
/// accepted) and must be newer than the timestamp a previous run stored (restoreStored()).
class SignatureReplayGuard {
 public:
  /// Accepts (and remembers) `timestamp` for the stream, or refuses it.
  bool accept(std::uint8_t sysid, std::uint8_t compid, std::uint8_t link_id, std::uint64_t timestamp,
              std::chrono::system_clock::time_point now);
  /// The timestamp a previous run of this system stored (SigningTimestampKeeper). The link signs
  /// above every timestamp it accepts and stores what it signs, so a stream's first frame at or
  /// below it can only be one from before the restart: refused, whatever the clock says (a
  /// companion computer without a real-time clock may boot an hour in the past, and the clock's
  /// one-minute window alone would then let old recorded frames in). It also starts the local time
  /// there, as the specification asks (the larger of the clock and the stored timestamp). Never lowers either.
  void restoreStored(std::uint64_t stored) {
    stored_floor_ = std::max(stored_floor_, stored);
    local_ = std::max(local_, stored);
  }
  /// The local time as the guard knows it: the larger of the clock at the last check, the stored
  /// timestamp and the newest timestamp accepted (0 before the first signed frame or restoreStored()).
  std::uint64_t localTimestamp() const { return local_; }
  /// The floor restoreStored() set (0: none).
  std::uint64_t storedFloor() const { return stored_floor_; }

 private:
  static constexpr std::uint64_t kNewStreamWindow = 60 * kSigningTicksPerSecond;  // one minute
  std::map<std::tuple<std::uint8_t, std::uint8_t, std::uint8_t>, std::uint64_t> last_;
  std::uint64_t local_ = 0;
  std::uint64_t stored_floor_ = 0;
};

}  // namespace safeland::mavlink
