// Our codec against an independent implementation: node-mavlink (npm, pinned by
// tests/mavlink_peer/package-lock.json). Our frames must decode there with the same field values
// (floats: the float32 of the value), and its frames must decode here. Skips when node or the
// installed package is missing (scripts/setup.sh installs it with npm ci).
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "safeland/mavlink/codec.hpp"
#include "safeland/mavlink/node_peer.hpp"
#include "sample_messages.hpp"

namespace fs = std::filesystem;
namespace ml = safeland::mavlink;
using nlohmann::json;

namespace {

using safeland::mavlink::testing::findInPath;
const fs::path kPeerDir = safeland::mavlink::testing::nodePeerDir();

// The JSON form of tests/mavlink_peer/common.js: 64-bit integers as decimal strings, non-finite
// floats as "NaN"/"Infinity"/"-Infinity", char arrays as strings.
struct ToJson {
  json& out;
  template <class T>
  static json value(const T& v) {
    if constexpr (std::is_same_v<T, std::uint64_t> || std::is_same_v<T, std::int64_t>) {
      return std::to_string(v);
    } else if constexpr (std::is_floating_point_v<T>) {
      if (std::isnan(v)) return "NaN";
      if (std::isinf(v)) return v > 0 ? "Infinity" : "-Infinity";
      return static_cast<double>(v);  // exact: every float is a double
    } else {
      return static_cast<std::int64_t>(v);
    }
  }
  template <class T>
  void operator()(const char* name, const T& v) { out[name] = value(v); }
  template <std::size_t N>
  void operator()(const char* name, const std::array<char, N>& v) { out[name] = ml::fixedString(v); }
  template <class T, std::size_t N>
  void operator()(const char* name, const std::array<T, N>& v) {
    json a = json::array();
    for (const T& e : v) a.push_back(value(e));
    out[name] = a;
  }
};

json fieldsJson(const ml::Message& m) {
  json fields = json::object();
  std::visit([&fields](const auto& msg) { std::decay_t<decltype(msg)>::wire(msg, ToJson{fields}); }, m);
  return fields;
}

// The samples, plus values that test the edges: NaN and infinity parameters, a mostly-zero
// message (truncated to one byte), the largest and smallest integers.
std::vector<ml::Message> peerMessages() {
  std::vector<ml::Message> out = ml::testing::sampleMessages();
  ml::CommandLong nan_params;
  nan_params.command = 400;
  nan_params.param1 = std::numeric_limits<float>::quiet_NaN();
  nan_params.param2 = std::numeric_limits<float>::infinity();
  nan_params.param3 = -std::numeric_limits<float>::infinity();
  nan_params.param4 = std::numeric_limits<float>::denorm_min();
  nan_params.param5 = -0.0f;
  nan_params.param7 = std::numeric_limits<float>::max();
  out.push_back(nan_params);
  ml::CommandAck mostly_zero;
  mostly_zero.command = 176;
  out.push_back(mostly_zero);
  ml::Timesync extremes;
  extremes.tc1 = std::numeric_limits<std::int64_t>::min();
  extremes.ts1 = -1;
  out.push_back(extremes);
  ml::Altitude big;
  big.time_usec = std::numeric_limits<std::uint64_t>::max();
  big.bottom_clearance = -1.0f;
  out.push_back(big);
  ml::StatusText full;
  full.severity = 2;
  full.text = ml::toFixedString<50>("01234567890123456789012345678901234567890123456789");  // 50: no NUL
  out.push_back(full);
  return out;
}

class MavlinkPeer : public ::testing::Test {
 protected:
  void SetUp() override {
    if (const std::string why = safeland::mavlink::testing::nodePeerMissing(); !why.empty()) GTEST_SKIP() << why;
    node_ = findInPath("node");
    dir_ = fs::temp_directory_path() /
           ("safeland_mavlink_peer_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override {
    if (!dir_.empty()) fs::remove_all(dir_);
  }

  // Runs a command; returns its stdout; fails the test on a non-zero exit.
  std::string run(const std::string& command) {
    std::string out;
    FILE* pipe = ::popen(command.c_str(), "r");
    if (!pipe) {
      ADD_FAILURE() << "cannot run " << command;
      return out;
    }
    char buf[4096];
    std::size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, pipe)) > 0) out.append(buf, n);
    const int status = ::pclose(pipe);
    EXPECT_EQ(status, 0) << command;
    return out;
  }
  std::string script(const char* name) const {
    return "'" + node_ + "' '" + (kPeerDir / name).string() + "'";
  }
  std::vector<json> decodeInNode(const std::vector<std::uint8_t>& bytes, const std::string& options = "") {
    const fs::path file = dir_ / "frames.hex";
    std::ofstream hex(file);
    static const char* digits = "0123456789abcdef";
    for (std::uint8_t b : bytes) hex << digits[b >> 4] << digits[b & 15];
    hex.close();
    std::vector<json> out;
    std::stringstream lines(run(script("decode.js") + options + " '" + file.string() + "'"));
    std::string line;
    while (std::getline(lines, line)) {
      if (!line.empty()) out.push_back(json::parse(line));
    }
    return out;
  }

  std::string node_;
  fs::path dir_;
};

}  // namespace

TEST_F(MavlinkPeer, OurFramesDecodeInNodeMavlink) {
  const auto messages = peerMessages();
  std::vector<std::uint8_t> stream;
  for (std::size_t i = 0; i < messages.size(); ++i) {
    const auto f = ml::encode(messages[i], static_cast<std::uint8_t>(100 + i), 42, 191);
    stream.insert(stream.end(), f.begin(), f.end());
  }
  const auto decoded = decodeInNode(stream);
  ASSERT_EQ(decoded.size(), messages.size());
  for (std::size_t i = 0; i < messages.size(); ++i) {
    SCOPED_TRACE(ml::messageName(messages[i]));
    const json& d = decoded[i];
    EXPECT_EQ(d["version"], 2);
    EXPECT_EQ(d["msgid"], ml::messageId(messages[i]));
    EXPECT_EQ(d["name"], ml::messageName(messages[i]));
    EXPECT_EQ(d["seq"], 100 + i);
    EXPECT_EQ(d["sysid"], 42);
    EXPECT_EQ(d["compid"], 191);
    const json expected = fieldsJson(messages[i]);
    EXPECT_EQ(d["fields"].size(), expected.size());
    for (const auto& [name, value] : expected.items()) {
      EXPECT_EQ(d["fields"][name], value) << name;
    }
  }
}

TEST_F(MavlinkPeer, OurV1FramesDecodeInNodeMavlink) {
  const auto messages = ml::testing::sampleMessages();
  std::vector<std::uint8_t> stream;
  std::vector<ml::Message> expected;  // the v1 view: extensions zero
  ml::Parser parser;
  std::size_t v1_count = 0;
  for (const auto& m : messages) {
    if (ml::messageId(m) > 255) continue;  // SETUP_SIGNING: MAVLink 2 only (encodeV1 throws)
    ++v1_count;
    const auto f = ml::encodeV1(m, 7, 3, 4);
    stream.insert(stream.end(), f.begin(), f.end());
    for (const auto& r : parser.feed(f)) expected.push_back(r.message);
  }
  ASSERT_EQ(expected.size(), v1_count);
  const auto decoded = decodeInNode(stream);
  ASSERT_EQ(decoded.size(), v1_count);
  for (std::size_t i = 0; i < v1_count; ++i) {
    SCOPED_TRACE(ml::messageName(expected[i]));
    EXPECT_EQ(decoded[i]["version"], 1);
    EXPECT_EQ(decoded[i]["fields"], fieldsJson(expected[i]));
  }
}

TEST_F(MavlinkPeer, NodeMavlinkFramesDecodeHere) {
  const auto messages = peerMessages();
  json input = json::array();
  for (std::size_t i = 0; i < messages.size(); ++i) {
    input.push_back({{"name", ml::messageName(messages[i])},
                     {"sysid", 3},
                     {"compid", 200},
                     {"seq", (i * 37) % 256},
                     {"fields", fieldsJson(messages[i])}});
  }
  const fs::path in = dir_ / "messages.json";
  const fs::path out = dir_ / "frames.bin";
  std::ofstream(in) << input.dump();
  run(script("encode.js") + " '" + in.string() + "' '" + out.string() + "'");
  std::ifstream file(out, std::ios::binary);
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  ASSERT_FALSE(bytes.empty());

  ml::Parser parser;
  const auto got = parser.feed(bytes);
  parser.finish();
  EXPECT_EQ(parser.stats().bytes_discarded, 0u);
  EXPECT_EQ(parser.stats().bad_crc, 0u);
  ASSERT_EQ(got.size(), messages.size());
  std::size_t at = 0;
  for (std::size_t i = 0; i < messages.size(); ++i) {
    SCOPED_TRACE(ml::messageName(messages[i]));
    EXPECT_EQ(got[i].header.version, 2);
    EXPECT_EQ(got[i].header.msgid, ml::messageId(messages[i]));
    EXPECT_EQ(got[i].header.seq, (i * 37) % 256);
    EXPECT_EQ(got[i].header.sysid, 3);
    EXPECT_EQ(got[i].header.compid, 200);
    EXPECT_EQ(fieldsJson(got[i].message), fieldsJson(messages[i]));
    // Same bytes as ours, truncation included.
    const auto ours = ml::encode(messages[i], got[i].header.seq, 3, 200);
    ASSERT_LE(at + ours.size(), bytes.size());
    EXPECT_EQ(std::vector<std::uint8_t>(bytes.begin() + static_cast<std::ptrdiff_t>(at),
                                        bytes.begin() + static_cast<std::ptrdiff_t>(at + ours.size())),
              ours);
    at += ours.size();
  }
}

namespace {

std::string hexOf(const ml::SigningKey& key) {
  static const char* digits = "0123456789abcdef";
  std::string out;
  for (std::uint8_t b : key) out += {digits[b >> 4], digits[b & 15]};
  return out;
}

}  // namespace

// Signing against node-mavlink's own SHA-256 signatures (MavLinkPacketSignature): ours verify there
// with the key (and fail with another), and its signed frames verify here, byte-identical to ours.
TEST_F(MavlinkPeer, OurSignedFramesVerifyInNodeMavlink) {
  const ml::SigningOptions signing{ml::signingKeyFromPassphrase("safeland peer"), 5, false};
  ml::Signer signer(signing);
  const auto messages = peerMessages();
  std::vector<std::uint8_t> stream;
  std::vector<std::uint64_t> timestamps;
  for (std::size_t i = 0; i < messages.size(); ++i) {
    const auto f = signer.encode(messages[i], static_cast<std::uint8_t>(i), 42, 191);
    timestamps.push_back(signer.lastTimestamp());
    stream.insert(stream.end(), f.begin(), f.end());
  }
  const auto decoded = decodeInNode(stream, " --key " + hexOf(signing.key));
  ASSERT_EQ(decoded.size(), messages.size());
  for (std::size_t i = 0; i < messages.size(); ++i) {
    SCOPED_TRACE(ml::messageName(messages[i]));
    ASSERT_TRUE(decoded[i].contains("signature"));
    EXPECT_EQ(decoded[i]["signature"]["matches"], true);
    EXPECT_EQ(decoded[i]["signature"]["link_id"], 5);
    EXPECT_EQ(decoded[i]["signature"]["timestamp"], timestamps[i]);
    EXPECT_EQ(decoded[i]["fields"], fieldsJson(messages[i]));
  }
  const auto wrong = decodeInNode(stream, " --key " + hexOf(ml::signingKeyFromPassphrase("not it")));
  ASSERT_EQ(wrong.size(), messages.size());
  for (const json& d : wrong) EXPECT_EQ(d["signature"]["matches"], false);
}

TEST_F(MavlinkPeer, NodeMavlinkSignedFramesVerifyHere) {
  const ml::SigningOptions signing{ml::signingKeyFromPassphrase("safeland peer"), 3, false};
  const auto messages = peerMessages();
  json input = json::array();
  for (std::size_t i = 0; i < messages.size(); ++i)
    input.push_back({{"name", ml::messageName(messages[i])}, {"sysid", 1}, {"compid", 1}, {"fields", fieldsJson(messages[i])}});
  const fs::path in = dir_ / "messages.json";
  const fs::path out = dir_ / "signed.bin";
  std::ofstream(in) << input.dump();
  const auto now_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                          std::chrono::system_clock::now().time_since_epoch()).count();
  run(script("encode.js") + " --key " + hexOf(signing.key) + " --link-id 3 --timestamp-ms " + std::to_string(now_ms) +
      " '" + in.string() + "' '" + out.string() + "'");
  std::ifstream file(out, std::ios::binary);
  const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());

  ml::Parser parser(ml::ParserOptions{false, signing});
  const auto got = parser.feed(bytes);
  EXPECT_EQ(parser.stats().signed_verified, messages.size());
  EXPECT_EQ(parser.stats().bytes_discarded, 0u);
  ASSERT_EQ(got.size(), messages.size());
  std::size_t at = 0;
  for (std::size_t i = 0; i < messages.size(); ++i) {
    SCOPED_TRACE(ml::messageName(messages[i]));
    EXPECT_EQ(fieldsJson(got[i].message), fieldsJson(messages[i]));
    // Frame i was signed at now_ms + i ms: our encoder gives the same bytes, signature included.
    const std::uint64_t timestamp = ml::signingTimestamp(std::chrono::system_clock::time_point(
        std::chrono::milliseconds(now_ms + static_cast<std::int64_t>(i))));
    const auto ours = ml::encodeSigned(messages[i], got[i].header.seq, 1, 1, signing, timestamp);
    ASSERT_LE(at + ours.size(), bytes.size());
    EXPECT_EQ(std::vector<std::uint8_t>(bytes.begin() + static_cast<std::ptrdiff_t>(at),
                                        bytes.begin() + static_cast<std::ptrdiff_t>(at + ours.size())),
              ours);
    at += ours.size();
  }
  ml::Parser other_key(ml::ParserOptions{false, ml::SigningOptions{ml::signingKeyFromPassphrase("not it"), 0, false}});
  EXPECT_TRUE(other_key.feed(bytes).empty());
  EXPECT_EQ(other_key.stats().bad_signature, messages.size());
}
