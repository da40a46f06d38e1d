// The signing timestamp across restarts and peers (the specification's "Timestamp handling"): stored
// in a file that a crash cannot leave half-written, never signed below after a restart, and brought
// up to the newest timestamp accepted from the peer.
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "safeland/mavlink/link.hpp"
#include "safeland/mavlink/signing.hpp"
#include "safeland/mavlink/stage_signing.hpp"
#include "wait_for.hpp"

namespace ml = safeland::mavlink;
namespace fs = std::filesystem;
using namespace std::chrono_literals;
using ::testing::HasSubstr;

namespace {

using safeland::mavlink::testing::waitFor;

ml::LinkOptions signedOptions(std::uint8_t link_id) {
  ml::LinkOptions o;
  o.signing = ml::SigningOptions{ml::signingKeyFromPassphrase("safeland"), link_id, false};
  return o;
}

constexpr std::uint64_t kHourTicks = 3600ull * 100000ull;  // 10 us units

class SigningTimestamp : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("safeland_signing_ts_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  static std::string readErrorOf(const std::string& file) {
    try {
      ml::readSigningTimestampFile(file);
    } catch (const std::exception& e) {
      return e.what();
    }
    return "";
  }
  fs::path dir_;
};

}  // namespace

TEST_F(SigningTimestamp, FileRoundTripsAndBadContentIsNamed) {
  const std::string file = path("ts");
  EXPECT_FALSE(ml::readSigningTimestampFile(file).has_value()) << "no file: the first run";
  ml::writeSigningTimestampFile(file, 123456789012345ull);
  EXPECT_EQ(ml::readSigningTimestampFile(file).value(), 123456789012345ull);
  EXPECT_FALSE(fs::exists(file + ".tmp")) << "the temporary file is renamed over the file";
  ml::writeSigningTimestampFile(file, 7);
  EXPECT_EQ(ml::readSigningTimestampFile(file).value(), 7u);
  for (const std::string bad : {"", "12ab", "-5", "281474976710656" /* 2^48 */, "1 2"}) {
    std::ofstream(file) << bad;
    const std::string error = readErrorOf(file);
    EXPECT_THAT(error, HasSubstr("'" + file + "'")) << "content '" << bad << "'";
    EXPECT_THAT(error, HasSubstr("one decimal number")) << "content '" << bad << "'";
  }
  try {
    ml::writeSigningTimestampFile(path("no/such/folder/ts"), 1);
    ADD_FAILURE() << "a file in a missing folder was written";
  } catch (const std::runtime_error& e) {
    EXPECT_THAT(e.what(), HasSubstr("no/such/folder/ts"));
  }
}

TEST(SigningTimestampSigner, AdvancedSignerNeverSignsBelowTheStoredTimestamp) {
  ml::Signer signer(ml::SigningOptions{ml::signingKeyFromPassphrase("safeland"), 0, false});
  const auto now = std::chrono::system_clock::now();
  const std::uint64_t stored = ml::signingTimestamp(now) + kHourTicks;  // the last run's clock was ahead
  signer.advanceTo(stored);
  signer.encode(ml::Heartbeat{}, 0, 1, 1, now);
  EXPECT_EQ(signer.lastTimestamp(), stored + 1);
  signer.advanceTo(5);  // never backwards
  signer.encode(ml::Heartbeat{}, 1, 1, 1, now);
  EXPECT_EQ(signer.lastTimestamp(), stored + 2);
  signer.encode(ml::Heartbeat{}, 2, 1, 1, now + 2h);  // the clock overtakes it
  EXPECT_EQ(signer.lastTimestamp(), ml::signingTimestamp(now + 2h));
}

// A companion computer whose clock lags (no real-time clock, no network yet) hears the autopilot's
// signed frames: it must then sign above the newest of them, or the autopilot may refuse its frames.
TEST(SigningTimestampLink, SignsAboveTheNewestTimestampAcceptedFromThePeer) {
  auto companion = ml::Link::open("udpin:127.0.0.1:0", signedOptions(1));
  auto autopilot = ml::Link::open("udpout:127.0.0.1:" + std::to_string(companion->localPort()), signedOptions(9));
  const std::uint64_t ahead = ml::signingTimestamp(std::chrono::system_clock::now()) + kHourTicks;
  autopilot->advanceSigningTimestamp(ahead);
  ASSERT_TRUE(autopilot->send(ml::Heartbeat{}));
  ASSERT_TRUE(waitFor([&] { return companion->latest<ml::Heartbeat>().has_value(); }));
  ASSERT_TRUE(companion->send(ml::Heartbeat{}));
  EXPECT_GT(companion->signingTimestamp(), ahead + 1);
  ASSERT_TRUE(waitFor([&] { return autopilot->stats().parser.signed_verified >= 1; }));
  EXPECT_EQ(autopilot->stats().parser.signature_replayed, 0u);
}

TEST_F(SigningTimestamp, KeeperContinuesAboveTheStoredTimestampAfterARestart) {
  const std::string file = path("signing_timestamp");
  const std::uint64_t stored = ml::signingTimestamp(std::chrono::system_clock::now()) + kHourTicks;
  ml::writeSigningTimestampFile(file, stored);
  std::uint64_t first_run_last = 0;
  {
    auto link = ml::Link::open("udpin:127.0.0.1:0", signedOptions(1));
    auto peer = ml::Link::open("udpout:127.0.0.1:" + std::to_string(link->localPort()), signedOptions(9));
    ASSERT_TRUE(peer->send(ml::Heartbeat{}));  // gives the udpin link its peer
    ASSERT_TRUE(waitFor([&] { return link->latest<ml::Heartbeat>().has_value(); }));
    ml::SigningTimestampKeeper keeper;
    std::string error;
    ASSERT_TRUE(keeper.start(file, *link, error)) << error;
    ASSERT_TRUE(link->send(ml::Heartbeat{}));
    first_run_last = link->signingTimestamp();
    EXPECT_EQ(first_run_last, stored + 1);
    keeper.store(*link);
    EXPECT_EQ(keeper.statsJson()["stored"].get<std::uint64_t>(), first_run_last);
  }
  EXPECT_EQ(ml::readSigningTimestampFile(file).value(), first_run_last);
  {  // the restart: a new link on the same endpoint form, the clock still behind the stored time
    auto link = ml::Link::open("udpin:127.0.0.1:0", signedOptions(1));
    auto peer = ml::Link::open("udpout:127.0.0.1:" + std::to_string(link->localPort()), signedOptions(9));
    ASSERT_TRUE(peer->send(ml::Heartbeat{}));
    ASSERT_TRUE(waitFor([&] { return link->latest<ml::Heartbeat>().has_value(); }));
    ml::SigningTimestampKeeper keeper;
    std::string error;
    ASSERT_TRUE(keeper.start(file, *link, error)) << error;
    ASSERT_TRUE(link->send(ml::Heartbeat{}));
    EXPECT_EQ(link->signingTimestamp(), first_run_last + 1);
  }
  std::ofstream(file) << "not a number";
  auto link = ml::Link::open("udpin:127.0.0.1:0", signedOptions(1));
  ml::SigningTimestampKeeper keeper;
  std::string error;
  EXPECT_FALSE(keeper.start(file, *link, error));
  EXPECT_THAT(error, HasSubstr("signing_timestamp_file"));
  EXPECT_THAT(error, HasSubstr(file));
}
