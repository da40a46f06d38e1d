// MAVLink 2 message signing: the frame layout, verification, the timestamp rules and key files.
// node-mavlink checks the same frames independently (mavlink_peer_test.cpp, MavlinkPeer.Signed*).
#include <sys/stat.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "safeland/mavlink/codec.hpp"
#include "safeland/mavlink/signing.hpp"

namespace ml = safeland::mavlink;
namespace fs = std::filesystem;
using Bytes = std::vector<std::uint8_t>;
using Clock = std::chrono::system_clock;

namespace {

ml::SigningOptions signingWith(const char* passphrase, std::uint8_t link_id = 0) {
  ml::SigningOptions o;
  o.key = ml::signingKeyFromPassphrase(passphrase);
  o.link_id = link_id;
  return o;
}

ml::Message heartbeat() {
  ml::Heartbeat hb;
  hb.type = 2;
  hb.autopilot = 12;
  hb.custom_mode = 0x01020304;
  return hb;
}

std::uint64_t timestampOf(const Bytes& frame) {
  std::uint64_t t = 0;
  for (int i = 5; i >= 0; --i) t = (t << 8) | frame[frame.size() - 12 + static_cast<std::size_t>(i)];
  return t;
}

ml::ParserStats parseAll(ml::Parser& parser, const std::vector<Bytes>& frames, std::size_t& delivered) {
  delivered = 0;
  for (const Bytes& f : frames) delivered += parser.feed(f).size();
  return parser.stats();
}

}  // namespace

TEST(MavlinkSigning, PassphraseKeyIsSha256OfIt) {
  // FIPS 180-2's test vector: SHA-256("abc").
  const ml::SigningKey key = ml::signingKeyFromPassphrase("abc");
  const Bytes expected = {0xba, 0x78, 0x16, 0xbf, 0x8f, 0x01, 0xcf, 0xea, 0x41, 0x41, 0x40, 0xde, 0x5d, 0xae, 0x22, 0x23,
                          0xb0, 0x03, 0x61, 0xa3, 0x96, 0x17, 0x7a, 0x9c, 0xb4, 0x10, 0xff, 0x61, 0xf2, 0x00, 0x15, 0xad};
  EXPECT_EQ(Bytes(key.begin(), key.end()), expected);
}

TEST(MavlinkSigning, TimestampCountsTenMicrosecondsFrom2015) {
  const Clock::time_point epoch2015 = Clock::from_time_t(1420070400);
  EXPECT_EQ(ml::signingTimestamp(epoch2015), 0u);
  EXPECT_EQ(ml::signingTimestamp(epoch2015 + std::chrono::seconds(1)), 100000u);
  EXPECT_EQ(ml::signingTimestamp(epoch2015 + std::chrono::microseconds(25)), 2u);
  EXPECT_EQ(ml::signingTimestamp(epoch2015 - std::chrono::hours(1)), 0u);
}

TEST(MavlinkSigning, FrameLayoutFlagLinkIdTimestampAndSignature) {
  const ml::SigningOptions signing = signingWith("safeland", 7);
  const std::uint64_t timestamp = 0x0000123456789ABCull;
  const Bytes plain = ml::encode(heartbeat(), 5, 1, 191);
  const Bytes frame = ml::encodeSigned(heartbeat(), 5, 1, 191, signing, timestamp);
  ASSERT_EQ(frame.size(), plain.size() + ml::kSignatureLength);
  EXPECT_EQ(frame[2], ml::kIncompatSigned);
  const std::size_t sig = plain.size();
  EXPECT_EQ(frame[sig], 7);
  EXPECT_EQ(timestampOf(frame), timestamp);
  const auto expected = ml::frameSignature(signing.key, frame.data(), frame.size() - 6);
  EXPECT_TRUE(std::equal(expected.begin(), expected.end(), frame.end() - 6));
  // The checksum covers the flag: a parser without the key sees a good frame it cannot verify.
  ml::Parser unverified(ml::ParserOptions{true, std::nullopt});
  EXPECT_EQ(unverified.feed(frame).size(), 1u);
  EXPECT_EQ(unverified.stats().signed_not_verified, 1u);
  EXPECT_EQ(unverified.stats().bad_crc, 0u);
}

TEST(MavlinkSigning, VerifySignedFrameGivesLinkIdAndTimestampOnlyForTheRightKeyAndBytes) {
  const ml::SigningOptions signing = signingWith("safeland", 9);
  const std::uint64_t timestamp = 0x0000A1B2C3D4E5F6ull;  // every byte distinct: catches a wrong byte order
  const Bytes frame = ml::encodeSigned(heartbeat(), 3, 1, 1, signing, timestamp);
  const auto ok = ml::verifySignedFrame(signing.key, frame.data(), frame.size());
  ASSERT_TRUE(ok.has_value());
  EXPECT_EQ(ok->link_id, 9);
  EXPECT_EQ(ok->timestamp, timestamp);
  EXPECT_FALSE(ml::verifySignedFrame(signingWith("not the key").key, frame.data(), frame.size()).has_value());
  for (const std::size_t at : {std::size_t{0}, std::size_t{10}, frame.size() - 13, frame.size() - 8, frame.size() - 1}) {
    Bytes altered = frame;  // the payload, the link id, the timestamp or the signature changed
    altered[at] ^= 0x01;
    EXPECT_FALSE(ml::verifySignedFrame(signing.key, altered.data(), altered.size()).has_value()) << "byte " << at;
  }
  EXPECT_FALSE(ml::verifySignedFrame(signing.key, frame.data(), 12).has_value());  // too short to hold a signature
}

TEST(MavlinkSigning, RightKeyDeliversWrongKeyOrTamperingDrops) {
  const ml::SigningOptions signing = signingWith("safeland");
  const std::uint64_t now = ml::signingTimestamp(Clock::now());
  const Bytes frame = ml::encodeSigned(heartbeat(), 0, 1, 1, signing, now);

  ml::Parser right(ml::ParserOptions{false, signing});
  const auto got = right.feed(frame);
  ASSERT_EQ(got.size(), 1u);
  EXPECT_EQ(std::get<ml::Heartbeat>(got[0].message).custom_mode, 0x01020304u);
  EXPECT_EQ(right.stats().signed_verified, 1u);

  ml::Parser wrong(ml::ParserOptions{false, signingWith("not the key")});
  EXPECT_TRUE(wrong.feed(frame).empty());
  EXPECT_EQ(wrong.stats().bad_signature, 1u);
  EXPECT_EQ(wrong.stats().bytes_discarded, frame.size());

  // A changed timestamp or signature byte (the checksum does not cover them) is caught by the hash.
  for (std::size_t at : {frame.size() - 12, frame.size() - 1}) {
    Bytes tampered = frame;
    tampered[at] ^= 0x01;
    ml::Parser parser(ml::ParserOptions{false, signing});
    EXPECT_TRUE(parser.feed(tampered).empty()) << "byte " << at;
    EXPECT_EQ(parser.stats().bad_signature, 1u) << "byte " << at;
  }
  // The next frame after a dropped one still arrives.
  ml::Parser parser(ml::ParserOptions{false, signing});
  Bytes stream = ml::encodeSigned(heartbeat(), 0, 1, 1, signingWith("other"), now);
  const Bytes good = ml::encodeSigned(heartbeat(), 1, 1, 1, signing, now + 1);
  stream.insert(stream.end(), good.begin(), good.end());
  EXPECT_EQ(parser.feed(stream).size(), 1u);
  EXPECT_EQ(parser.stats().bad_signature, 1u);
}

TEST(MavlinkSigning, ReplayedOrOldFramesAreDroppedPerStream) {
  const ml::SigningOptions signing = signingWith("safeland");
  const std::uint64_t now = ml::signingTimestamp(Clock::now());
  ml::Parser parser(ml::ParserOptions{false, signing});
  std::size_t delivered = 0;
  const Bytes first = ml::encodeSigned(heartbeat(), 0, 1, 1, signing, now);
  ml::ParserStats s = parseAll(parser, {first, first}, delivered);  // the same frame played again
  EXPECT_EQ(delivered, 1u);
  EXPECT_EQ(s.signature_replayed, 1u);
  // Older than the stream's last: dropped; newer: delivered.
  s = parseAll(parser, {ml::encodeSigned(heartbeat(), 1, 1, 1, signing, now - 1),
                        ml::encodeSigned(heartbeat(), 2, 1, 1, signing, now + 1)}, delivered);
  EXPECT_EQ(delivered, 1u);
  EXPECT_EQ(s.signature_replayed, 2u);
  // Another link id or component is another stream with its own last timestamp.
  ml::SigningOptions link2 = signing;
  link2.link_id = 2;
  s = parseAll(parser, {ml::encodeSigned(heartbeat(), 3, 1, 1, link2, now),
                        ml::encodeSigned(heartbeat(), 4, 1, 2, signing, now)}, delivered);
  EXPECT_EQ(delivered, 2u);
  // A new stream's first frame: 30 s old is accepted, 2 minutes old is a recording played back.
  const std::uint64_t second = 100000;
  s = parseAll(parser, {ml::encodeSigned(heartbeat(), 5, 1, 3, signing, now - 30 * second),
                        ml::encodeSigned(heartbeat(), 6, 1, 4, signing, now - 120 * second)}, delivered);
  EXPECT_EQ(delivered, 1u);
  EXPECT_EQ(s.signature_replayed, 3u);
  EXPECT_EQ(s.signed_verified, 5u);
}

TEST(MavlinkSigning, UnsignedFramesDroppedUnlessAccepted) {
  ml::SigningOptions signing = signingWith("safeland");
  const Bytes v2 = ml::encode(heartbeat(), 0, 1, 1);
  const Bytes v1 = ml::encodeV1(heartbeat(), 1, 1, 1);
  ml::Parser strict(ml::ParserOptions{false, signing});
  std::size_t delivered = 0;
  ml::ParserStats s = parseAll(strict, {v2, v1}, delivered);
  EXPECT_EQ(delivered, 0u);
  EXPECT_EQ(s.unsigned_rejected, 2u);
  signing.accept_unsigned = true;
  ml::Parser lenient(ml::ParserOptions{false, signing});
  s = parseAll(lenient, {v2, v1}, delivered);
  EXPECT_EQ(delivered, 2u);
  EXPECT_EQ(s.unsigned_rejected, 0u);
}

TEST(MavlinkSigning, SignerTimestampsIncreaseEvenWhenTheClockDoesNot) {
  ml::Signer signer(signingWith("safeland"));
  const Clock::time_point t = Clock::now();
  const Bytes a = signer.encode(heartbeat(), 0, 1, 1, t);
  const Bytes b = signer.encode(heartbeat(), 1, 1, 1, t);                           // same clock reading
  const Bytes c = signer.encode(heartbeat(), 2, 1, 1, t - std::chrono::seconds(5));  // clock stepped back
  EXPECT_EQ(timestampOf(a), ml::signingTimestamp(t));
  EXPECT_EQ(timestampOf(b), timestampOf(a) + 1);
  EXPECT_EQ(timestampOf(c), timestampOf(b) + 1);
  // And a receiver with the key takes all three.
  ml::Parser parser(ml::ParserOptions{false, signingWith("safeland")});
  std::size_t delivered = 0;
  parseAll(parser, {a, b, c}, delivered);
  EXPECT_EQ(delivered, 3u);
}

class SigningKeyFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("safeland_signing_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& text, mode_t mode) {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    ::chmod(p.c_str(), mode);
    return p.string();
  }
  static std::string errorOf(const std::string& path) {
    try {
      ml::readSigningKeyFile(path);
    } catch (const std::exception& e) {
      return e.what();
    }
    return "";
  }
  fs::path dir_;
};

// A FIFO would block the read and a device never end it: refused before reading.
TEST_F(SigningKeyFile, AFifoOrADeviceIsRefusedBeforeReading) {
  const std::string fifo = (dir_ / "key.fifo").string();
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_NE(errorOf(fifo).find("is not a regular file; refused before reading"), std::string::npos) << errorOf(fifo);
  EXPECT_NE(errorOf("/dev/zero").find("is not a regular file"), std::string::npos) << errorOf("/dev/zero");
}

TEST_F(SigningKeyFile, ReadsSixtyFourHexDigits) {
  // sha256("abc"), as `printf %s abc | sha256sum` prints it.
  const std::string path =
      write("key.hex", "  ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad\n", 0600);
  EXPECT_EQ(ml::readSigningKeyFile(path), ml::signingKeyFromPassphrase("abc"));
}

TEST_F(SigningKeyFile, RefusesReadableByOthersMissingOrMalformedWithoutPrintingIt) {
  const std::string digits = "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad";
  const std::string open = write("open.hex", digits, 0644);
  EXPECT_NE(errorOf(open).find("chmod 600"), std::string::npos) << errorOf(open);
  EXPECT_NE(errorOf(open).find(open), std::string::npos);
  const std::string missing = (dir_ / "missing.hex").string();
  EXPECT_NE(errorOf(missing).find(missing), std::string::npos);
  for (const std::string& bad : {digits.substr(0, 63), digits + "0", "zz" + digits.substr(2), std::string()}) {
    const std::string path = write("bad.hex", bad, 0600);
    const std::string error = errorOf(path);
    EXPECT_NE(error.find("64 hexadecimal digits"), std::string::npos) << error;
    if (!bad.empty()) {
      EXPECT_EQ(error.find(bad.substr(0, 16)), std::string::npos) << "the key leaked: " << error;
    }
  }
}
