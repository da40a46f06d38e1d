#pragma once
/// MAVLink framing: encoding messages into MAVLink 2 (and MAVLink 1) frames, and a stream parser
/// that takes arbitrary byte chunks and gives back the messages it can verify. See
/// framework/mavlink/README.md for what is accepted, dropped and counted.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <map>
#include <optional>
#include <utility>
#include <vector>

#include "safeland/mavlink/messages.hpp"
#include "safeland/mavlink/signing.hpp"

namespace safeland::mavlink {

inline constexpr std::uint8_t kMagicV1 = 0xFE;
inline constexpr std::uint8_t kMagicV2 = 0xFD;
inline constexpr std::size_t kHeaderLengthV1 = 6;   ///< magic, len, seq, sysid, compid, msgid
inline constexpr std::size_t kHeaderLengthV2 = 10;  ///< magic, len, incompat, compat, seq, sysid, compid, msgid x3
inline constexpr std::size_t kChecksumLength = 2;
inline constexpr std::size_t kSignatureLength = 13;
inline constexpr std::uint8_t kIncompatSigned = 0x01;  ///< the only incompatibility flag defined
inline constexpr std::size_t kMaxFrameLength = kHeaderLengthV2 + 255 + kChecksumLength + kSignatureLength;
/// What the parser may hold between feeds: a frame of unknown id waits until any checkable frame
/// that starts inside it is complete (found by fuzzing: tests/fuzz/mavlink_fuzz.cpp), so up to two frames.
inline constexpr std::size_t kMaxBufferedBytes = 2 * kMaxFrameLength;

/// The header fields of a received frame.
struct FrameHeader {
  std::uint8_t version = 2;  ///< 1 (0xFE) or 2 (0xFD)
  std::uint8_t payload_length = 0;  ///< as sent (v2: possibly truncated)
  std::uint8_t incompat_flags = 0;
  std::uint8_t compat_flags = 0;
  std::uint8_t seq = 0;
  std::uint8_t sysid = 0;
  std::uint8_t compid = 0;
  std::uint32_t msgid = 0;
};

/// A MAVLink 2 frame of `payload` (its full length, `length` bytes): trailing zero bytes are cut
/// (at least one byte is kept), then header, payload and CRC-16/MCRF4XX (over the header without
/// the magic byte, the payload and `crc_extra`) go to `out`, which must hold kMaxFrameLength
/// bytes. Returns the frame length. No signature, no flags.
std::size_t encodeFrameV2(std::uint32_t msgid, std::uint8_t crc_extra, const std::uint8_t* payload,
                          std::size_t length, std::uint8_t seq, std::uint8_t sysid, std::uint8_t compid,
                          std::uint8_t* out);
/// The same with these incompatibility flags in the header (kIncompatSigned for a frame that a
/// signature will follow: the flags are under the checksum).
std::size_t encodeFrameV2(std::uint32_t msgid, std::uint8_t crc_extra, const std::uint8_t* payload,
                          std::size_t length, std::uint8_t seq, std::uint8_t sysid, std::uint8_t compid,
                          std::uint8_t* out, std::uint8_t incompat_flags);
/// A MAVLink 1 frame (msgid below 256, payload not truncated: the non-extension part only).
std::size_t encodeFrameV1(std::uint8_t msgid, std::uint8_t crc_extra, const std::uint8_t* payload,
                          std::size_t length, std::uint8_t seq, std::uint8_t sysid, std::uint8_t compid,
                          std::uint8_t* out);

/// `message` as a MAVLink 2 frame.
std::vector<std::uint8_t> encode(const Message& message, std::uint8_t seq, std::uint8_t sysid,
                                 std::uint8_t compid);
/// `message` as a MAVLink 1 frame (extension fields are not sent in MAVLink 1). Throws
/// std::invalid_argument, naming the message, for an id above 255 (SETUP_SIGNING), which MAVLink 1
/// cannot carry.
std::vector<std::uint8_t> encodeV1(const Message& message, std::uint8_t seq, std::uint8_t sysid,
                                   std::uint8_t compid);

/// Encodes the messages of one sender (system, component) with its own sequence counter.
class Encoder {
 public:
  Encoder(std::uint8_t sysid, std::uint8_t compid) : sysid_(sysid), compid_(compid) {}
  /// The next MAVLink 2 frame; the sequence number wraps at 256.
  std::vector<std::uint8_t> encode(const Message& message) {
    return mavlink::encode(message, seq_++, sysid_, compid_);
  }
  std::uint8_t nextSeq() const { return seq_; }

 private:
  std::uint8_t sysid_;
  std::uint8_t compid_;
  std::uint8_t seq_ = 0;
};

/// A message as received.
struct Received {
  FrameHeader header;
  Message message;
};

/// Sequence bookkeeping of one sender (sysid, compid).
struct SourceStats {
  std::uint64_t messages = 0;
  std::uint64_t gaps = 0;        ///< times the sequence jumped forward by 2..128
  std::uint64_t lost = 0;        ///< frames missing in those jumps
  std::uint64_t duplicates = 0;  ///< same sequence number as the previous frame
  std::uint64_t reordered = 0;   ///< a jump of more than 128 (i.e. backwards)
  std::uint8_t last_seq = 0;
};

/// What the parser saw. bytes_received == bytes_accepted + bytes_discarded + Parser::pending().
struct ParserStats {
  std::uint64_t bytes_received = 0;
  std::uint64_t bytes_accepted = 0;   ///< bytes of frames delivered
  std::uint64_t bytes_discarded = 0;  ///< every other byte (garbage, rejected or dropped frames)
  std::uint64_t messages = 0;         ///< delivered
  std::uint64_t messages_v1 = 0;      ///< of which MAVLink 1
  std::uint64_t bad_crc = 0;          ///< known id, checksum wrong
  std::uint64_t unknown_msgid = 0;    ///< id this codec does not know (checksum cannot be checked)
  std::uint64_t unknown_incompat_flags = 0;  ///< v2 frame with a flag other than signed: not parsed
  std::uint64_t signed_not_verified = 0;     ///< signed v2 frames, no key given: checksum good, signature not checked
  std::uint64_t signed_verified = 0;         ///< signed frames whose signature matched our key (delivered)
  std::uint64_t bad_signature = 0;           ///< signed frames whose signature did not match our key (dropped)
  std::uint64_t signature_replayed = 0;      ///< good signature, but a timestamp not newer than its stream's last, or a new stream's more than a minute old or not newer than the stored timestamp (dropped)
  std::uint64_t unsigned_rejected = 0;       ///< unsigned (or MAVLink 1) frames while signing is on without accept_unsigned (dropped)
  std::uint64_t oversized = 0;   ///< payload longer than the known message (delivered, extra bytes ignored)
  std::uint64_t truncated = 0;   ///< frame cut off by the end of the stream (finish())
  std::uint64_t sequence_gaps = 0;        ///< sum over senders of SourceStats::gaps
  std::uint64_t sequence_lost = 0;        ///< sum of SourceStats::lost
  std::uint64_t sequence_duplicates = 0;  ///< sum of SourceStats::duplicates
  std::uint64_t sequence_reordered = 0;   ///< sum of SourceStats::reordered
  std::map<std::pair<std::uint8_t, std::uint8_t>, SourceStats> sources;  ///< by (sysid, compid)
};

struct ParserOptions {
  /// Without `signing`: deliver signed frames (checksum checked, signature not). Off: they are
  /// counted and dropped.
  bool accept_unverified_signed = false;
  /// Verify signatures with this key (signing.hpp): frames signed with another key, replayed
  /// frames and (unless accept_unsigned) unsigned frames are counted and dropped.
  std::optional<SigningOptions> signing;
};

/// Stream parser. feed() any chunk of bytes; complete, verified frames of known messages come out.
/// A frame that fails (bad checksum, unknown id, unknown flags) costs only its start byte: the
/// parser rescans from the next byte, so a spurious start byte in garbage never swallows the
/// real frame behind it. Memory is bounded: pending() <= kMaxBufferedBytes (two frames).
class Parser {
 public:
  explicit Parser(ParserOptions options = {}) : options_(options) {}

  /// Parses `n` bytes; calls `on_message` for each message, in order.
  void feed(const std::uint8_t* data, std::size_t n, const std::function<void(const Received&)>& on_message);
  /// Parses `n` bytes; returns the messages.
  std::vector<Received> feed(const std::uint8_t* data, std::size_t n);
  std::vector<Received> feed(const std::vector<std::uint8_t>& bytes) { return feed(bytes.data(), bytes.size()); }
  /// End of stream: nothing more will come. Frames still complete in the buffer are delivered
  /// (an unknown-id frame at the very end is skipped whole); a frame cut off by the end counts as
  /// truncated and its bytes as discarded. The parser can be fed again afterwards.
  void finish(const std::function<void(const Received&)>& on_message);
  std::vector<Received> finish();

  const ParserStats& stats() const { return stats_; }
  /// With signing: the local time as the replay guard knows it (SignatureReplayGuard::localTimestamp).
  std::uint64_t signingLocalTimestamp() const { return replay_guard_.localTimestamp(); }
  /// With signing: the timestamp a previous run stored, the floor for streams not yet seen
  /// (SignatureReplayGuard::restoreStored).
  void restoreSigningTimestamp(std::uint64_t stored) { replay_guard_.restoreStored(stored); }
  /// Bytes buffered, waiting for the rest of a frame.
  std::size_t pending() const { return buffer_.size() - start_; }

 private:
  enum class Step { kNeedMore, kConsumed, kRejected };
  Step tryFrame(const std::function<void(const Received&)>& on_message, bool at_end);
  void parse(const std::function<void(const Received&)>& on_message, bool at_end);
  void countSequence(const FrameHeader& header);
  void discard(std::size_t n);

  bool signatureAccepted(const std::uint8_t* frame, std::size_t total, const FrameHeader& header);

  ParserOptions options_;
  ParserStats stats_;
  SignatureReplayGuard replay_guard_;
  std::vector<std::uint8_t> buffer_;
  std::size_t start_ = 0;  ///< first unparsed byte in buffer_
};

}  // namespace safeland::mavlink
