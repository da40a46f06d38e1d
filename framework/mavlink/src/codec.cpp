#include "safeland/mavlink/codec.hpp"

#include <algorithm>
#include <array>
#include <cstring>
#include <stdexcept>
#include <string>
#include <type_traits>

#include "safeland/mavlink/crc.hpp"

namespace safeland::mavlink {

namespace {

std::uint16_t frameCrc(const std::uint8_t* header_after_magic, std::size_t n, std::uint8_t crc_extra) {
  return crcAccumulate(crc_extra, crcAccumulate(header_after_magic, n, kCrcInit));
}

bool isMagic(std::uint8_t b) { return b == kMagicV2 || b == kMagicV1; }

struct Payload {
  std::array<std::uint8_t, 255> bytes{};
  std::size_t length = 0;  // full (kMaxLength)
  std::size_t v1_length = 0;  // without extensions (kMinLength)
  std::uint32_t id = 0;
  std::uint8_t crc_extra = 0;
};

Payload payloadOf(const Message& message) {
  Payload p;
  std::visit(
      [&p](const auto& m) {
        using M = std::decay_t<decltype(m)>;
        p.length = encodePayload(m, p.bytes.data());
        p.v1_length = M::kMinLength;
        p.id = M::kId;
        p.crc_extra = M::kCrcExtra;
      },
      message);
  return p;
}

}  // namespace

std::size_t encodeFrameV2(std::uint32_t msgid, std::uint8_t crc_extra, const std::uint8_t* payload,
                          std::size_t length, std::uint8_t seq, std::uint8_t sysid, std::uint8_t compid,
                          std::uint8_t* out) {
  return encodeFrameV2(msgid, crc_extra, payload, length, seq, sysid, compid, out, 0);
}

std::size_t encodeFrameV2(std::uint32_t msgid, std::uint8_t crc_extra, const std::uint8_t* payload,
                          std::size_t length, std::uint8_t seq, std::uint8_t sysid, std::uint8_t compid,
                          std::uint8_t* out, std::uint8_t incompat_flags) {
  std::size_t len = std::min<std::size_t>(length, 255);
  while (len > 1 && payload[len - 1] == 0) --len;  // trailing-zero truncation, at least one byte kept
  out[0] = kMagicV2;
  out[1] = static_cast<std::uint8_t>(len);
  out[2] = incompat_flags;
  out[3] = 0;  // compatibility flags
  out[4] = seq;
  out[5] = sysid;
  out[6] = compid;
  out[7] = static_cast<std::uint8_t>(msgid & 0xFF);
  out[8] = static_cast<std::uint8_t>((msgid >> 8) & 0xFF);
  out[9] = static_cast<std::uint8_t>((msgid >> 16) & 0xFF);
  if (len) std::memcpy(out + kHeaderLengthV2, payload, len);
  const std::uint16_t crc = frameCrc(out + 1, kHeaderLengthV2 - 1 + len, crc_extra);
  out[kHeaderLengthV2 + len] = static_cast<std::uint8_t>(crc & 0xFF);
  out[kHeaderLengthV2 + len + 1] = static_cast<std::uint8_t>(crc >> 8);
  return kHeaderLengthV2 + len + kChecksumLength;
}

std::size_t encodeFrameV1(std::uint8_t msgid, std::uint8_t crc_extra, const std::uint8_t* payload,
                          std::size_t length, std::uint8_t seq, std::uint8_t sysid, std::uint8_t compid,
                          std::uint8_t* out) {
  const std::size_t len = std::min<std::size_t>(length, 255);
  out[0] = kMagicV1;
  out[1] = static_cast<std::uint8_t>(len);
  out[2] = seq;
  out[3] = sysid;
  out[4] = compid;
  out[5] = msgid;
  if (len) std::memcpy(out + kHeaderLengthV1, payload, len);
  const std::uint16_t crc = frameCrc(out + 1, kHeaderLengthV1 - 1 + len, crc_extra);
  out[kHeaderLengthV1 + len] = static_cast<std::uint8_t>(crc & 0xFF);
  out[kHeaderLengthV1 + len + 1] = static_cast<std::uint8_t>(crc >> 8);
  return kHeaderLengthV1 + len + kChecksumLength;
}

std::vector<std::uint8_t> encode(const Message& message, std::uint8_t seq, std::uint8_t sysid,
                                 std::uint8_t compid) {
  const Payload p = payloadOf(message);
  std::vector<std::uint8_t> out(kMaxFrameLength);
  out.resize(encodeFrameV2(p.id, p.crc_extra, p.bytes.data(), p.length, seq, sysid, compid, out.data()));
  return out;
}

std::vector<std::uint8_t> encodeSigned(const Message& message, std::uint8_t seq, std::uint8_t sysid,
                                       std::uint8_t compid, const SigningOptions& signing,
                                       std::uint64_t timestamp) {
  const Payload p = payloadOf(message);
  std::vector<std::uint8_t> out(kMaxFrameLength);
  std::size_t n =
      encodeFrameV2(p.id, p.crc_extra, p.bytes.data(), p.length, seq, sysid, compid, out.data(), kIncompatSigned);
  out[n++] = signing.link_id;
  for (int i = 0; i < 6; ++i) out[n++] = static_cast<std::uint8_t>((timestamp >> (8 * i)) & 0xFF);
  const auto signature = frameSignature(signing.key, out.data(), n);
  std::copy(signature.begin(), signature.end(), out.begin() + static_cast<std::ptrdiff_t>(n));
  out.resize(n + signature.size());
  return out;
}

std::vector<std::uint8_t> encodeV1(const Message& message, std::uint8_t seq, std::uint8_t sysid,
                                   std::uint8_t compid) {
  const Payload p = payloadOf(message);
  if (p.id > 255)  // the v1 header has one byte for the id; never send another message's id
    throw std::invalid_argument(std::string("MAVLink 1 cannot carry ") + messageName(message) + " (id " +
                                std::to_string(p.id) + " > 255); send it as MAVLink 2");
  std::vector<std::uint8_t> out(kMaxFrameLength);
  out.resize(encodeFrameV1(static_cast<std::uint8_t>(p.id), p.crc_extra, p.bytes.data(), p.v1_length, seq,
                           sysid, compid, out.data()));
  return out;
}

void Parser::discard(std::size_t n) {
  start_ += n;
  stats_.bytes_discarded += n;
}

void Parser::countSequence(const FrameHeader& h) {
  SourceStats& s = stats_.sources[{h.sysid, h.compid}];
  if (s.messages > 0) {
    const std::uint8_t d = static_cast<std::uint8_t>(h.seq - s.last_seq);
    if (d == 0) {
      ++s.duplicates;
      ++stats_.sequence_duplicates;
    } else if (d > 128) {
      ++s.reordered;
      ++stats_.sequence_reordered;
    } else if (d > 1) {
      ++s.gaps;
      ++stats_.sequence_gaps;
      s.lost += d - 1u;
      stats_.sequence_lost += d - 1u;
    }
  }
  s.last_seq = h.seq;
  ++s.messages;
}

namespace {

// A start byte's header, read without judging it.
struct Candidate {
  FrameHeader h;
  std::size_t header_length = 0;
  std::size_t total = 0;  // whole frame, signature included
  bool unknown_flags = false;
  const MessageInfo* info = nullptr;
};

// False when `avail` bytes do not hold the header yet.
bool readHeader(const std::uint8_t* p, std::size_t avail, Candidate& c) {
  if (p[0] == kMagicV2) {
    if (avail < kHeaderLengthV2) return false;
    c.header_length = kHeaderLengthV2;
    c.h.version = 2;
    c.h.payload_length = p[1];
    c.h.incompat_flags = p[2];
    c.h.compat_flags = p[3];
    c.h.seq = p[4];
    c.h.sysid = p[5];
    c.h.compid = p[6];
    c.h.msgid = static_cast<std::uint32_t>(p[7]) | (static_cast<std::uint32_t>(p[8]) << 8) |
                (static_cast<std::uint32_t>(p[9]) << 16);
  } else {
    if (avail < kHeaderLengthV1) return false;
    c.header_length = kHeaderLengthV1;
    c.h.version = 1;
    c.h.payload_length = p[1];
    c.h.seq = p[2];
    c.h.sysid = p[3];
    c.h.compid = p[4];
    c.h.msgid = p[5];
  }
  c.unknown_flags = (c.h.incompat_flags & ~kIncompatSigned) != 0;
  const bool is_signed = (c.h.incompat_flags & kIncompatSigned) != 0;
  c.total = c.header_length + c.h.payload_length + kChecksumLength + (is_signed ? kSignatureLength : 0);
  c.info = findMessage(c.h.msgid);
  return true;
}

// The checksum of a complete candidate of a known id.
bool checksumGood(const std::uint8_t* p, const Candidate& c) {
  const std::size_t crc_at = c.header_length + c.h.payload_length;
  const std::uint16_t expected = frameCrc(p + 1, crc_at - 1, c.info->crc_extra);
  return expected == static_cast<std::uint16_t>(p[crc_at] | (p[crc_at + 1] << 8));
}

}  // namespace

Parser::Step Parser::tryFrame(const std::function<void(const Received&)>& on_message, bool at_end) {
  const std::uint8_t* p = buffer_.data() + start_;
  const std::size_t avail = pending();
  Candidate c;
  if (!readHeader(p, avail, c)) return Step::kNeedMore;
  if (c.unknown_flags) {
    // A flag this parser does not know may change the framing: nothing after it can be trusted.
    ++stats_.unknown_incompat_flags;
    return Step::kRejected;
  }
  if (!c.info) {
    // The checksum cannot be checked. Skip the frame whole only when the next frame starts right
    // after it (or the stream ends there) and no checkable frame starts inside it; else this start
    // byte was garbage, and rescanning from the next byte loses nothing.
    if (avail < c.total || (avail == c.total && !at_end)) return Step::kNeedMore;
    if (avail > c.total && !isMagic(p[c.total])) return Step::kRejected;
    for (std::size_t k = 1; k < c.total; ++k) {
      if (!isMagic(p[k])) continue;
      Candidate inner;
      if (!readHeader(p + k, avail - k, inner)) {
        if (!at_end) return Step::kNeedMore;
        continue;
      }
      if (inner.unknown_flags || !inner.info) continue;
      if (avail - k < inner.total) {
        if (!at_end) return Step::kNeedMore;
        continue;
      }
      if (checksumGood(p + k, inner)) return Step::kRejected;
    }
    ++stats_.unknown_msgid;
    discard(c.total);
    return Step::kConsumed;
  }
  if (avail < c.total) return Step::kNeedMore;
  if (!checksumGood(p, c)) {
    ++stats_.bad_crc;
    return Step::kRejected;
  }
  const FrameHeader& h = c.h;
  if (options_.signing) {
    if (!signatureAccepted(p, c.total, h)) {
      discard(c.total);  // a real frame (its checksum is good), just not one we may act on
      return Step::kConsumed;
    }
  } else if (h.incompat_flags & kIncompatSigned) {
    ++stats_.signed_not_verified;
    if (!options_.accept_unverified_signed) {
      discard(c.total);
      return Step::kConsumed;
    }
  }
  std::array<std::uint8_t, 255> payload{};  // zero-extension of a truncated payload
  std::memcpy(payload.data(), p + c.header_length, std::min<std::size_t>(h.payload_length, c.info->max_length));
  if (h.payload_length > c.info->max_length) ++stats_.oversized;
  Received r{h, Message{}};
  decodeMessage(h.msgid, payload.data(), r.message);
  start_ += c.total;
  stats_.bytes_accepted += c.total;
  ++stats_.messages;
  if (h.version == 1) ++stats_.messages_v1;
  countSequence(h);
  if (on_message) on_message(r);
  return Step::kConsumed;
}

bool Parser::signatureAccepted(const std::uint8_t* frame, std::size_t total, const FrameHeader& h) {
  if (!(h.incompat_flags & kIncompatSigned)) {
    if (options_.signing->accept_unsigned) return true;
    ++stats_.unsigned_rejected;
    return false;
  }
  const auto verified = verifySignedFrame(options_.signing->key, frame, total);
  if (!verified) {
    ++stats_.bad_signature;
    return false;
  }
  if (!replay_guard_.accept(h.sysid, h.compid, verified->link_id, verified->timestamp, std::chrono::system_clock::now())) {
    ++stats_.signature_replayed;
    return false;
  }
  ++stats_.signed_verified;
  return true;
}

void Parser::parse(const std::function<void(const Received&)>& on_message, bool at_end) {
  for (;;) {
    std::size_t i = start_;
    while (i < buffer_.size() && !isMagic(buffer_[i])) ++i;
    if (i > start_) discard(i - start_);
    if (pending() == 0) break;
    const Step step = tryFrame(on_message, at_end);
    if (step == Step::kNeedMore) {
      if (!at_end) break;
      // End of stream: this start byte's frame will never be complete.
      ++stats_.truncated;
      discard(1);
    } else if (step == Step::kRejected) {
      discard(1);
    }
  }
  if (start_ > 0) {
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<std::ptrdiff_t>(start_));
    start_ = 0;
  }
}

void Parser::feed(const std::uint8_t* data, std::size_t n, const std::function<void(const Received&)>& on_message) {
  if (n == 0 || data == nullptr) return;
  stats_.bytes_received += n;
  buffer_.insert(buffer_.end(), data, data + n);
  parse(on_message, false);
}

std::vector<Received> Parser::feed(const std::uint8_t* data, std::size_t n) {
  std::vector<Received> out;
  feed(data, n, [&out](const Received& r) { out.push_back(r); });
  return out;
}

void Parser::finish(const std::function<void(const Received&)>& on_message) { parse(on_message, true); }

std::vector<Received> Parser::finish() {
  std::vector<Received> out;
  finish([&out](const Received& r) { out.push_back(r); });
  return out;
}

}  // namespace safeland::mavlink
