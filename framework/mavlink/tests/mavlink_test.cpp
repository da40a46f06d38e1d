#include <algorithm>
#include <cstring>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "safeland/mavlink/codec.hpp"
#include "safeland/mavlink/crc.hpp"
#include "safeland/mavlink/messages.hpp"
#include "sample_messages.hpp"

namespace ml = safeland::mavlink;
using ml::testing::dump;
using ml::testing::sampleMessages;

namespace {

using Bytes = std::vector<std::uint8_t>;

Bytes fromHex(const std::string& hex) {
  Bytes out;
  for (std::size_t i = 0; i + 1 < hex.size(); i += 2) out.push_back(static_cast<std::uint8_t>(std::stoul(hex.substr(i, 2), nullptr, 16)));
  return out;
}

// A v2 frame with a payload given byte by byte (any length, any flags), checksum made right.
Bytes rawFrameV2(std::uint32_t msgid, std::uint8_t crc_extra, const Bytes& payload, std::uint8_t seq = 0,
                 std::uint8_t incompat = 0, std::size_t signature = 0) {
  Bytes f = {ml::kMagicV2, static_cast<std::uint8_t>(payload.size()), incompat, 0, seq, 1, 1,
             static_cast<std::uint8_t>(msgid), static_cast<std::uint8_t>(msgid >> 8), static_cast<std::uint8_t>(msgid >> 16)};
  f.insert(f.end(), payload.begin(), payload.end());
  const std::uint16_t crc = ml::crcAccumulate(crc_extra, ml::crcAccumulate(f.data() + 1, f.size() - 1, ml::kCrcInit));
  f.push_back(static_cast<std::uint8_t>(crc & 0xFF));
  f.push_back(static_cast<std::uint8_t>(crc >> 8));
  for (std::size_t i = 0; i < signature; ++i) f.push_back(static_cast<std::uint8_t>(0xA0 + i));
  return f;
}

Bytes allSampleFrames(std::uint8_t first_seq = 0) {
  Bytes all;
  std::uint8_t seq = first_seq;
  for (const ml::Message& m : sampleMessages()) {
    const Bytes f = ml::encode(m, seq++, 1, 191);
    all.insert(all.end(), f.begin(), f.end());
  }
  return all;
}

struct Collect {
  std::vector<std::pair<std::string, std::size_t>> fields;
  template <class T>
  void operator()(const char* name, const T&) { fields.emplace_back(name, sizeof(T)); }
};

void expectInvariant(const ml::Parser& p) {
  const ml::ParserStats& s = p.stats();
  EXPECT_EQ(s.bytes_received, s.bytes_accepted + s.bytes_discarded + p.pending());
}

}  // namespace

TEST(MavlinkCrc, Mcrf4xxCheckValue) {
  EXPECT_EQ(ml::crc16("123456789"), 0x6F91);
  EXPECT_EQ(ml::crc16(""), 0xFFFF);
}

// The constants the message structs carry, recomputed from their XML field lists, and both
// compared with the values the MAVLink documentation and generators use.
TEST(MavlinkCrcExtra, RecomputedFromFieldListsMatchesKnownConstants) {
  const std::map<std::string, int> known = {
      {"HEARTBEAT", 50},        {"ATTITUDE", 39},        {"LOCAL_POSITION_NED", 185},
      {"GLOBAL_POSITION_INT", 104}, {"DISTANCE_SENSOR", 85}, {"ALTITUDE", 47},
      {"EXTENDED_SYS_STATE", 130}, {"LANDING_TARGET", 200}, {"SET_POSITION_TARGET_LOCAL_NED", 143},
      {"COMMAND_LONG", 152},    {"COMMAND_ACK", 143},    {"TIMESYNC", 34},
      {"STATUSTEXT", 83},       {"SETUP_SIGNING", 71}};
  ASSERT_EQ(ml::knownMessages().size(), known.size());
  for (const ml::MessageInfo& info : ml::knownMessages()) {
    SCOPED_TRACE(info.name);
    ASSERT_TRUE(known.count(info.name));
    EXPECT_EQ(ml::computeCrcExtra(info.name, info.fields, info.field_count), known.at(info.name));
    EXPECT_EQ(info.crc_extra, known.at(info.name));
    EXPECT_EQ(ml::findMessage(info.id), &info);
  }
  EXPECT_EQ(ml::findMessage(1), nullptr);  // SYS_STATUS: not known here
}

// What wire() packs is what the field list says: same names, same order, same sizes, and the
// lengths the structs declare.
TEST(MavlinkLayout, WireOrderMatchesFieldList) {
  for (const ml::Message& m : sampleMessages()) {
    std::visit(
        [](const auto& msg) {
          using M = std::decay_t<decltype(msg)>;
          SCOPED_TRACE(M::kName);
          Collect c;
          M::wire(msg, c);
          const auto layout = ml::wireLayout(M::kFields.data(), M::kFields.size());
          ASSERT_EQ(c.fields.size(), layout.size());
          std::size_t min_length = 0;
          for (std::size_t i = 0; i < layout.size(); ++i) {
            EXPECT_EQ(c.fields[i].first, layout[i].field->name) << "field " << i;
            EXPECT_EQ(c.fields[i].second, layout[i].size) << layout[i].field->name;
            if (!layout[i].field->extension) min_length = layout[i].offset + layout[i].size;
          }
          EXPECT_EQ(layout.back().offset + layout.back().size, M::kMaxLength);
          EXPECT_EQ(min_length, M::kMinLength);
          std::array<std::uint8_t, 255> buf{};
          EXPECT_EQ(ml::encodePayload(msg, buf.data()), M::kMaxLength);
        },
        m);
  }
}

TEST(MavlinkLayout, LittleEndianAtDocumentedOffsets) {
  ml::LandingTarget lt;
  lt.time_usec = 0x0102030405060708ull;
  lt.target_num = 0xAB;
  lt.distance = 1.0f;  // 0x3F800000
  lt.position_valid = 1;
  std::array<std::uint8_t, 255> buf{};
  ml::encodePayload(lt, buf.data());
  EXPECT_EQ(buf[0], 0x08);
  EXPECT_EQ(buf[7], 0x01);
  EXPECT_EQ(buf[16], 0x00);  // distance at 16
  EXPECT_EQ(buf[19], 0x3F);
  EXPECT_EQ(buf[18], 0x80);
  EXPECT_EQ(buf[28], 0xAB);  // target_num after the floats
  EXPECT_EQ(buf[59], 1);     // position_valid, the last extension
}

TEST(MavlinkRoundTrip, EveryMessageV2) {
  std::uint8_t seq = 250;
  for (const ml::Message& m : sampleMessages()) {
    SCOPED_TRACE(ml::messageName(m));
    const Bytes frame = ml::encode(m, seq, 42, 191);
    ml::Parser parser;
    const auto got = parser.feed(frame);
    ASSERT_EQ(got.size(), 1u);
    EXPECT_EQ(got[0].header.version, 2);
    EXPECT_EQ(got[0].header.seq, seq);
    EXPECT_EQ(got[0].header.sysid, 42);
    EXPECT_EQ(got[0].header.compid, 191);
    EXPECT_EQ(got[0].header.msgid, ml::messageId(m));
    EXPECT_EQ(got[0].message.index(), m.index());
    EXPECT_EQ(dump(got[0].message), dump(m));
    EXPECT_EQ(parser.stats().bytes_accepted, frame.size());
    ++seq;
  }
}

TEST(MavlinkRoundTrip, EveryMessageV1DropsExtensions) {
  for (const ml::Message& m : sampleMessages()) {
    SCOPED_TRACE(ml::messageName(m));
    if (ml::messageId(m) > 255) {  // SETUP_SIGNING: MAVLink 2 only
      EXPECT_THROW(ml::encodeV1(m, 9, 1, 1), std::invalid_argument);
      continue;
    }
    const Bytes frame = ml::encodeV1(m, 9, 1, 1);
    ASSERT_EQ(frame[0], ml::kMagicV1);
    ml::Parser parser;
    const auto got = parser.feed(frame);
    ASSERT_EQ(got.size(), 1u);
    EXPECT_EQ(got[0].header.version, 1);
    EXPECT_EQ(parser.stats().messages_v1, 1u);
    // Re-encoding the sample's non-extension part only: the v1 frame of the decoded message is
    // byte-identical, and its extension fields are zero.
    EXPECT_EQ(ml::encodeV1(got[0].message, 9, 1, 1), frame);
  }
  ml::CommandAck ack;
  ack.command = 400;
  ack.result = 4;
  ack.progress = 50;
  ml::Parser parser;
  const auto got = parser.feed(ml::encodeV1(ack, 0, 1, 1));
  ASSERT_EQ(got.size(), 1u);
  const auto& decoded = std::get<ml::CommandAck>(got[0].message);
  EXPECT_EQ(decoded.command, 400);
  EXPECT_EQ(decoded.result, 4);
  EXPECT_EQ(decoded.progress, 0);
}

// Frames made by node-mavlink 2.3.0 (MavLinkProtocolV1) and checked by hand against the header
// layout: FE len seq sysid compid msgid payload crc_lo crc_hi.
TEST(MavlinkV1, DecodesHandMadeFrames) {
  // HEARTBEAT seq 200 from 7/1: custom_mode 0x00040003, type 2, autopilot 3, base_mode 0x51,
  // system_status 4, mavlink_version 3.
  const Bytes hb = fromHex("fe09c8070100030004000203510403f688");
  // ATTITUDE seq 5 from 1/1: time_boot_ms 1000, roll 0.5, pitch -0.25, yaw 1.
  const Bytes att = fromHex("fe1c0501011ee80300000000003f000080be0000803f000000000000000000000000280b");
  ml::Parser parser;
  Bytes both = hb;
  both.insert(both.end(), att.begin(), att.end());
  const auto got = parser.feed(both);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].header.version, 1);
  EXPECT_EQ(got[0].header.seq, 200);
  EXPECT_EQ(got[0].header.sysid, 7);
  const auto& h = std::get<ml::Heartbeat>(got[0].message);
  EXPECT_EQ(h.custom_mode, 0x00040003u);
  EXPECT_EQ(h.type, 2);
  EXPECT_EQ(h.autopilot, 3);
  EXPECT_EQ(h.base_mode, 0x51);
  EXPECT_EQ(h.system_status, 4);
  EXPECT_EQ(h.mavlink_version, 3);
  const auto& a = std::get<ml::Attitude>(got[1].message);
  EXPECT_EQ(a.time_boot_ms, 1000u);
  EXPECT_EQ(a.roll, 0.5f);
  EXPECT_EQ(a.pitch, -0.25f);
  EXPECT_EQ(a.yaw, 1.0f);
  EXPECT_EQ(a.yawspeed, 0.0f);
  // And our encoder makes the same bytes.
  EXPECT_EQ(ml::encodeV1(h, 200, 7, 1), hb);
}

TEST(MavlinkFraming, TrailingZerosTruncatedAndZeroExtended) {
  ml::CommandAck ack;
  ack.command = 176;  // MAV_CMD_DO_SET_MODE: 0xB0 0x00, everything after is zero
  const Bytes f = ml::encode(ack, 0, 1, 1);
  EXPECT_EQ(f[1], 1);  // payload cut to one byte
  EXPECT_EQ(f.size(), ml::kHeaderLengthV2 + 1 + ml::kChecksumLength);
  ml::Parser parser;
  auto got = parser.feed(f);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(std::get<ml::CommandAck>(got[0].message).command, 176);
  EXPECT_EQ(got[0].header.payload_length, 1);

  const Bytes zero = ml::encode(ml::ExtendedSysState{}, 0, 1, 1);  // all zero: one byte kept
  EXPECT_EQ(zero[1], 1);
  EXPECT_EQ(zero[ml::kHeaderLengthV2], 0);
  EXPECT_EQ(parser.feed(zero).size(), 1u);

  ml::LandingTarget lt;  // extensions zero: cut back to the last non-zero base byte
  lt.time_usec = 5;
  lt.frame = 1;
  EXPECT_EQ(ml::encode(lt, 0, 1, 1)[1], 30);

  // A payload shorter than the message's fields without extensions (a sender truncating): zero-extended.
  const Bytes shortAtt = rawFrameV2(ml::Attitude::kId, ml::Attitude::kCrcExtra, {0x10, 0x27, 0, 0, 0, 0, 0x80, 0x3F});
  got = parser.feed(shortAtt);
  ASSERT_EQ(got.size(), 1u);
  const auto& a = std::get<ml::Attitude>(got[0].message);
  EXPECT_EQ(a.time_boot_ms, 10000u);
  EXPECT_EQ(a.roll, 1.0f);
  EXPECT_EQ(a.yawspeed, 0.0f);
  EXPECT_EQ(parser.stats().oversized, 0u);
}

TEST(MavlinkParser, SplitByteByByte) {
  const Bytes all = allSampleFrames();
  ml::Parser parser;
  std::vector<ml::Received> got;
  for (std::uint8_t b : all) parser.feed(&b, 1, [&got](const ml::Received& r) { got.push_back(r); });
  const auto samples = sampleMessages();
  ASSERT_EQ(got.size(), samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) EXPECT_EQ(dump(got[i].message), dump(samples[i]));
  EXPECT_EQ(parser.stats().bytes_discarded, 0u);
  EXPECT_EQ(parser.stats().sequence_gaps, 0u);
  EXPECT_EQ(parser.pending(), 0u);
  expectInvariant(parser);
}

TEST(MavlinkParser, ResynchronisesAfterGarbage) {
  // Garbage with start bytes in it, including a v2 header that claims 255 bytes of payload.
  const Bytes garbage = {0x00, 0xFD, 0x11, 0xFE, 0xFE, 0x03, 0xFD, 0xFF, 0x00, 0x00, 0x00, 0x01, 0x01, 0x1E, 0x00, 0x00, 0x42};
  const Bytes frames = allSampleFrames();
  Bytes stream = garbage;
  stream.insert(stream.end(), frames.begin(), frames.end());
  stream.insert(stream.end(), garbage.begin(), garbage.end());
  stream.insert(stream.end(), frames.begin(), frames.end());
  ml::Parser parser;
  const auto got = parser.feed(stream);
  EXPECT_EQ(got.size(), 2 * sampleMessages().size());
  EXPECT_EQ(parser.stats().bytes_discarded, 2 * garbage.size());
  EXPECT_EQ(parser.pending(), 0u);
  expectInvariant(parser);
}

TEST(MavlinkParser, BadCrcIsCountedAndTheNextFrameStillArrives) {
  Bytes a = ml::encode(sampleMessages()[1], 0, 1, 1);
  const Bytes b = ml::encode(sampleMessages()[2], 1, 1, 1);
  a[ml::kHeaderLengthV2 + 3] ^= 0x04;  // one bit of the payload
  Bytes stream = a;
  stream.insert(stream.end(), b.begin(), b.end());
  ml::Parser parser;
  const auto got = parser.feed(stream);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].header.msgid, ml::LocalPositionNed::kId);
  EXPECT_EQ(parser.stats().bad_crc, 1u);
  EXPECT_EQ(parser.stats().bytes_discarded, a.size());
  expectInvariant(parser);

  // A checksum made with the wrong CRC_EXTRA (another dialect's definition) fails too.
  ml::Parser other;
  EXPECT_TRUE(other.feed(rawFrameV2(ml::Attitude::kId, 40, Bytes(28, 1))).empty());
  EXPECT_EQ(other.stats().bad_crc, 1u);
}

TEST(MavlinkParser, UnknownIdSkippedWhole) {
  // SYS_STATUS (id 1) is not known here; its payload holds start bytes that must not confuse us.
  Bytes unknown = rawFrameV2(1, 124, {0xFD, 0x05, 0x00, 0x00, 0xFE, 0x09, 0x00, 0x01, 0x01, 0x00, 0x07});
  const Bytes known = ml::encode(sampleMessages()[0], 3, 1, 1);
  Bytes stream = unknown;
  stream.insert(stream.end(), known.begin(), known.end());
  ml::Parser parser;
  const auto got = parser.feed(stream);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(parser.stats().unknown_msgid, 1u);
  EXPECT_EQ(parser.stats().bytes_discarded, unknown.size());
  // At the very end of a stream an unknown frame is skipped once finish() says so.
  ml::Parser tail;
  EXPECT_TRUE(tail.feed(unknown).empty());
  EXPECT_EQ(tail.pending(), unknown.size());
  EXPECT_TRUE(tail.finish().empty());
  EXPECT_EQ(tail.stats().unknown_msgid, 1u);
  EXPECT_EQ(tail.stats().truncated, 0u);
  expectInvariant(tail);
}

TEST(MavlinkParser, UnknownIncompatibilityFlagRejected) {
  const Bytes f = rawFrameV2(ml::ExtendedSysState::kId, ml::ExtendedSysState::kCrcExtra, {3, 4}, 0, 0x02);
  ml::Parser parser;
  EXPECT_TRUE(parser.feed(f).empty());
  EXPECT_EQ(parser.stats().unknown_incompat_flags, 1u);
  EXPECT_EQ(parser.stats().bytes_discarded, f.size());
}

TEST(MavlinkParser, SignedFramesCountedAndDroppedUnlessAccepted) {
  const Bytes f = rawFrameV2(ml::ExtendedSysState::kId, ml::ExtendedSysState::kCrcExtra, {3, 4}, 0,
                             ml::kIncompatSigned, ml::kSignatureLength);
  const Bytes next = ml::encode(sampleMessages()[0], 1, 1, 1);
  Bytes stream = f;
  stream.insert(stream.end(), next.begin(), next.end());
  ml::Parser parser;
  auto got = parser.feed(stream);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(got[0].header.msgid, ml::Heartbeat::kId);
  EXPECT_EQ(parser.stats().signed_not_verified, 1u);
  EXPECT_EQ(parser.stats().bytes_discarded, f.size());

  ml::ParserOptions options;
  options.accept_unverified_signed = true;
  ml::Parser lenient(options);
  got = lenient.feed(stream);
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].header.incompat_flags, ml::kIncompatSigned);
  EXPECT_EQ(std::get<ml::ExtendedSysState>(got[0].message).landed_state, 4);
  EXPECT_EQ(lenient.stats().signed_not_verified, 1u);
}

TEST(MavlinkParser, OversizedPayloadDecodedAndCounted) {
  // A newer definition with one more extension field: the known part decodes.
  const Bytes f = rawFrameV2(ml::ExtendedSysState::kId, ml::ExtendedSysState::kCrcExtra, {3, 4, 9, 9});
  ml::Parser parser;
  const auto got = parser.feed(f);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(std::get<ml::ExtendedSysState>(got[0].message).vtol_state, 3);
  EXPECT_EQ(parser.stats().oversized, 1u);
}

TEST(MavlinkParser, TruncatedAtEndOfStream) {
  const Bytes whole = ml::encode(sampleMessages()[7], 0, 1, 1);
  const Bytes half(whole.begin(), whole.begin() + static_cast<std::ptrdiff_t>(whole.size() / 2));
  ml::Parser parser;
  EXPECT_TRUE(parser.feed(half).empty());
  EXPECT_EQ(parser.pending(), half.size());
  EXPECT_TRUE(parser.finish().empty());
  EXPECT_EQ(parser.stats().truncated, 1u);
  EXPECT_EQ(parser.pending(), 0u);
  EXPECT_EQ(parser.stats().bytes_discarded, half.size());
  // A spurious start byte claiming a long frame does not hide complete frames behind it.
  ml::Parser tail;
  Bytes stream = {0xFD, 0xF0, 0x00, 0x00, 0x00, 0x01, 0x01, 0x1E, 0x00, 0x00};
  stream.insert(stream.end(), whole.begin(), whole.end());
  EXPECT_TRUE(tail.feed(stream).empty());
  EXPECT_EQ(tail.finish().size(), 1u);
  EXPECT_EQ(tail.stats().truncated, 1u);
  expectInvariant(tail);
}

TEST(MavlinkParser, SequenceGapsDuplicatesAndReorderingPerSender) {
  const ml::Message hb = sampleMessages()[0];
  ml::Parser parser;
  for (std::uint8_t seq : {10, 11, 14, 14, 15, 3, 4}) parser.feed(ml::encode(hb, seq, 1, 1));
  for (std::uint8_t seq : {254, 255, 0, 1}) parser.feed(ml::encode(hb, seq, 2, 1));  // wraps: no gap
  const ml::ParserStats& s = parser.stats();
  EXPECT_EQ(s.messages, 11u);
  EXPECT_EQ(s.sequence_gaps, 1u);
  EXPECT_EQ(s.sequence_lost, 2u);
  EXPECT_EQ(s.sequence_duplicates, 1u);
  EXPECT_EQ(s.sequence_reordered, 1u);
  ASSERT_EQ(s.sources.size(), 2u);
  const ml::SourceStats& a = s.sources.at({1, 1});
  EXPECT_EQ(a.messages, 7u);
  EXPECT_EQ(a.gaps, 1u);
  EXPECT_EQ(a.last_seq, 4);
  const ml::SourceStats& b = s.sources.at({2, 1});
  EXPECT_EQ(b.gaps + b.duplicates + b.reordered, 0u);
}

// Never crashes, never reads out of bounds (run under the sanitizer build), keeps its byte
// accounting, and still finds almost every intact frame among random bytes and damaged frames.
TEST(MavlinkParser, RandomBytesRobustness) {
  std::mt19937 rng(20240615);
  const auto samples = sampleMessages();
  ml::Parser parser;
  std::size_t intact = 0;
  std::size_t delivered = 0;
  for (int round = 0; round < 4000; ++round) {
    Bytes chunk;
    const int kind = static_cast<int>(rng() % 4);
    const std::size_t garbage = rng() % 300;
    for (std::size_t i = 0; i < garbage; ++i) {
      // Random bytes, with start bytes far more often than chance.
      const std::uint32_t r = rng();
      chunk.push_back(r % 16 == 0 ? ml::kMagicV2 : r % 16 == 1 ? ml::kMagicV1 : static_cast<std::uint8_t>(r >> 8));
    }
    if (kind >= 1) {
      const ml::Message& m = samples[rng() % samples.size()];
      Bytes f = (rng() % 5 == 0 && ml::messageId(m) <= 255) ? ml::encodeV1(m, static_cast<std::uint8_t>(round), 1, 1)
                                 : ml::encode(m, static_cast<std::uint8_t>(round), 1, 1);
      if (kind == 2) {
        f[rng() % f.size()] ^= static_cast<std::uint8_t>(1 + rng() % 255);  // damaged
      } else if (kind == 3) {
        f.resize(rng() % f.size());  // cut short
      } else {
        ++intact;
      }
      chunk.insert(chunk.end(), f.begin(), f.end());
    }
    // Fed in random pieces.
    std::size_t at = 0;
    while (at < chunk.size()) {
      const std::size_t n = std::min<std::size_t>(chunk.size() - at, 1 + rng() % 64);
      parser.feed(chunk.data() + at, n, [&delivered](const ml::Received&) { ++delivered; });
      at += n;
    }
    if (round % 97 == 0) expectInvariant(parser);
  }
  parser.finish([&delivered](const ml::Received&) { ++delivered; });
  expectInvariant(parser);
  EXPECT_EQ(parser.pending(), 0u);
  EXPECT_EQ(parser.stats().messages, delivered);
  // A damaged or cut frame followed by garbage can, rarely, still hide the next intact frame
  // (an unknown-id look-alike whose end happens to land on a start byte); and random bytes can,
  // very rarely, pass a checksum.
  EXPECT_GE(delivered, intact * 97 / 100);
  EXPECT_LE(delivered, intact + intact / 100);
  EXPECT_GT(parser.stats().bad_crc, 0u);
  EXPECT_GT(parser.stats().bytes_discarded, 0u);

  // Pure noise, large chunks.
  ml::Parser noise;
  std::size_t found = 0;
  for (int round = 0; round < 200; ++round) {
    Bytes chunk(1 + rng() % 4096);
    for (auto& b : chunk) b = static_cast<std::uint8_t>(rng());
    noise.feed(chunk.data(), chunk.size(), [&found](const ml::Received&) { ++found; });
  }
  noise.finish([&found](const ml::Received&) { ++found; });
  expectInvariant(noise);
  EXPECT_LE(found, 2u);
}

// Found by tests/fuzz/mavlink_fuzz.cpp (the input is committed): a frame of unknown id with a known
// frame starting inside it is held until that one is complete, so the parser held more than one
// frame (the documentation said one). Memory stays bounded by kMaxBufferedBytes (two frames), and
// every byte is accounted for.
TEST(MavlinkParser, UnknownIdFrameHoldingASecondFrameStaysWithinTwoFrames) {
  std::ifstream in(std::string(SAFELAND_MAVLINK_TEST_DATA) + "/fuzz_unknown_id_frame_holds_a_second_frame.bin", std::ios::binary);
  const Bytes input((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_GT(input.size(), 1u);
  const std::size_t chunk = 1 + (input[0] >> 2);  // as the fuzz target feeds it
  ml::Parser parser;
  std::size_t most = 0;
  for (std::size_t at = 1; at < input.size(); at += chunk) {
    parser.feed(input.data() + at, std::min(chunk, input.size() - at), nullptr);
    most = std::max(most, parser.pending());
    EXPECT_LE(parser.pending(), ml::kMaxBufferedBytes);
  }
  EXPECT_GT(most, ml::kMaxFrameLength) << "this input holds more than one frame at some point";
  parser.finish(nullptr);
  expectInvariant(parser);
  EXPECT_EQ(parser.pending(), 0u);
}
