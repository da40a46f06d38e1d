// The signing timestamp across restarts and peers (the specification's "Timestamp handling"): stored
// in a file that a crash cannot leave half-written, never signed below after a restart, and brought
// up to the newest timestamp accepted from the peer.
#include <arpa/inet.h>
#include <sys/stat.h>
#include <netinet/in.h>
#include <sys/socket.h>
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

constexpr std::uint64_t kHourTicks = 3600 * ml::kSigningTicksPerSecond;
constexpr std::uint64_t kMinuteTicks = 60 * ml::kSigningTicksPerSecond;

// Sends raw bytes to 127.0.0.1:port from a socket of its own: an attacker replaying a recorded frame.
void sendRaw(int port, const std::vector<std::uint8_t>& bytes) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(static_cast<std::uint16_t>(port));
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const ssize_t sent = ::sendto(fd, bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to);
  ::close(fd);
  ASSERT_EQ(sent, static_cast<ssize_t>(bytes.size()));
}

// A signed udpin link that has heard its peer (so it can send), and that peer.
struct LinkWithPeer {
  std::shared_ptr<ml::Link> link, peer;
};
LinkWithPeer signedLinkWithPeer() {
  LinkWithPeer l;
  l.link = ml::Link::open("udpin:127.0.0.1:0", signedOptions(1));
  l.peer = ml::Link::open("udpout:127.0.0.1:" + std::to_string(l.link->localPort()), signedOptions(9));
  EXPECT_TRUE(l.peer->send(ml::Heartbeat{}));  // gives the udpin link its peer
  EXPECT_TRUE(waitFor([&] { return l.link->latest<ml::Heartbeat>().has_value(); }));
  return l;
}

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
  const std::string fifo = path("ts.fifo");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  EXPECT_NE(readErrorOf(fifo).find("is not a regular file; refused before reading"), std::string::npos)
      << "a FIFO would block the read: " << readErrorOf(fifo);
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
    auto [link, peer] = signedLinkWithPeer();
    ml::SigningTimestampKeeper keeper;
    std::string error;
    ASSERT_TRUE(keeper.start(file, *link, error)) << error;
    ASSERT_TRUE(link->send(ml::Heartbeat{}));
    first_run_last = link->signingTimestamp();
    EXPECT_EQ(first_run_last, stored + ml::SigningTimestampKeeper::kRestartMarginTicks + 1);
    keeper.store(*link);
    EXPECT_EQ(keeper.statsJson()["stored"].get<std::uint64_t>(), first_run_last);
  }
  EXPECT_EQ(ml::readSigningTimestampFile(file).value(), first_run_last);
  {  // the restart: a new link on the same endpoint form, the clock still behind the stored time
    auto [link, peer] = signedLinkWithPeer();
    ml::SigningTimestampKeeper keeper;
    std::string error;
    ASSERT_TRUE(keeper.start(file, *link, error)) << error;
    ASSERT_TRUE(link->send(ml::Heartbeat{}));
    EXPECT_EQ(link->signingTimestamp(), first_run_last + ml::SigningTimestampKeeper::kRestartMarginTicks + 1);
  }
  std::ofstream(file) << "not a number";
  auto link = ml::Link::open("udpin:127.0.0.1:0", signedOptions(1));
  ml::SigningTimestampKeeper keeper;
  std::string error;
  EXPECT_FALSE(keeper.start(file, *link, error));
  EXPECT_THAT(error, HasSubstr("signing_timestamp_file"));
  EXPECT_THAT(error, HasSubstr(file));
}

// A crash between two stores: the first run signs on for almost a store interval after its last
// store and dies without storing again. The restarted run, its clock still an hour behind, must sign
// above every timestamp the first run used, or the autopilot drops its frames as replays (until
// safeland 0.7 it signed from the stored value + 1, inside the range the crashed run had used).
TEST_F(SigningTimestamp, RestartAfterACrashSignsAboveWhatTheCrashedRunSigned) {
  const std::string file = path("signing_timestamp");
  const std::uint64_t stored = ml::signingTimestamp(std::chrono::system_clock::now()) + kHourTicks;
  ml::writeSigningTimestampFile(file, stored);
  const std::uint64_t interval_ticks = ml::SigningTimestampKeeper::kStoreInterval.count() * ml::kSigningTicksPerSecond;
  std::uint64_t crashed_run_last = 0;
  {
    auto [link, peer] = signedLinkWithPeer();
    ml::SigningTimestampKeeper keeper;
    std::string error;
    ASSERT_TRUE(keeper.start(file, *link, error)) << error;
    ASSERT_TRUE(link->send(ml::Heartbeat{}));
    keeper.store(*link);  // the last store before the crash
    // The run's clock moves on for just under an interval while it keeps sending (the clock is
    // an hour behind, so the signer's own timestamps stand for it), then it dies: no store.
    link->advanceSigningTimestamp(link->signingTimestamp() + interval_ticks - 1);
    ASSERT_TRUE(link->send(ml::Heartbeat{}));
    crashed_run_last = link->signingTimestamp();
  }
  ASSERT_LT(ml::readSigningTimestampFile(file).value(), crashed_run_last) << "the crash lost the last interval";
  auto [link, peer] = signedLinkWithPeer();
  ml::SigningTimestampKeeper keeper;
  std::string error;
  ASSERT_TRUE(keeper.start(file, *link, error)) << error;
  ASSERT_TRUE(link->send(ml::Heartbeat{}));
  EXPECT_GT(link->signingTimestamp(), crashed_run_last);
}

// The receiving side after a restart (the specification: the local timestamp starts at the larger of
// the clock and the stored one). The clock of the restarted system is an hour behind the stored
// timestamp; a frame signed 5 minutes before that timestamp is well within the clock's one-minute
// window for a new stream, so only the stored timestamp can tell it is from before the restart.
TEST(SigningTimestampGuard, NewStreamsMustBeNewerThanTheStoredTimestamp) {
  const auto now = std::chrono::system_clock::now();
  const std::uint64_t stored = ml::signingTimestamp(now) + kHourTicks;
  const std::uint64_t recorded = stored - 5 * kMinuteTicks;  // signed before the stored timestamp
  {  // the guard as it was: the clock alone lets the recorded frame in
    ml::SignatureReplayGuard guard;
    EXPECT_TRUE(guard.accept(1, 1, 0, recorded, now));
  }
  ml::SignatureReplayGuard guard;
  guard.restoreStored(stored);
  EXPECT_EQ(guard.localTimestamp(), stored) << "the local time starts at the stored timestamp";
  EXPECT_FALSE(guard.accept(1, 1, 0, recorded, now));
  EXPECT_FALSE(guard.accept(1, 1, 0, stored, now)) << "the stored timestamp itself was already used";
  EXPECT_FALSE(guard.accept(2, 1, 0, stored - 30 * ml::kSigningTicksPerSecond, now)) << "another stream, 30 s before it";
  EXPECT_TRUE(guard.accept(1, 1, 0, stored + 1, now)) << "a fresh frame";
  EXPECT_TRUE(guard.accept(2, 1, 0, stored + 2, now)) << "a fresh frame of another stream";
  guard.restoreStored(5);  // never lowered
  EXPECT_EQ(guard.storedFloor(), stored);
  EXPECT_FALSE(guard.accept(3, 1, 0, recorded, now));
}

// End to end over UDP: the first run accepts a signed frame from a peer whose time is an hour ahead
// of this clock and stores its timestamp at the end; after the restart the same frame, played back
// by someone else, is refused and counted, and a fresh frame of the peer is accepted.
TEST_F(SigningTimestamp, FrameFromBeforeARestartIsRefusedWhenTheClockLags) {
  const std::string file = path("signing_timestamp");
  const ml::SigningOptions peer_signing{ml::signingKeyFromPassphrase("safeland"), 9, false};
  const std::uint64_t peer_time = ml::signingTimestamp(std::chrono::system_clock::now()) + kHourTicks;
  const std::vector<std::uint8_t> recorded = ml::encodeSigned(ml::Heartbeat{}, 0, 1, 1, peer_signing, peer_time);
  {
    auto link = ml::Link::open("udpin:127.0.0.1:0", signedOptions(1));
    ml::SigningTimestampKeeper keeper;
    std::string error;
    ASSERT_TRUE(keeper.start(file, *link, error)) << error;
    sendRaw(link->localPort(), recorded);
    ASSERT_TRUE(waitFor([&] { return link->latest<ml::Heartbeat>().has_value(); }));
    keeper.store(*link);
  }
  const std::uint64_t stored = ml::readSigningTimestampFile(file).value();
  ASSERT_GE(stored, peer_time) << "the link signs above, and stores, what it accepted";

  auto link = ml::Link::open("udpin:127.0.0.1:0", signedOptions(1));
  ml::SigningTimestampKeeper keeper;
  std::string error;
  ASSERT_TRUE(keeper.start(file, *link, error)) << error;
  sendRaw(link->localPort(), recorded);
  ASSERT_TRUE(waitFor([&] { return link->stats().parser.signature_replayed >= 1; }))
      << "the frame from before the restart was not refused";
  EXPECT_FALSE(link->latest<ml::Heartbeat>().has_value());
  EXPECT_EQ(link->stats().parser.signed_verified, 0u);
  ml::Heartbeat fresh_heartbeat;
  fresh_heartbeat.custom_mode = 42;
  sendRaw(link->localPort(), ml::encodeSigned(fresh_heartbeat, 1, 1, 1, peer_signing, stored + 1));
  ASSERT_TRUE(waitFor([&] { return link->latest<ml::Heartbeat>().has_value(); }));
  EXPECT_EQ(link->latest<ml::Heartbeat>()->message.custom_mode, 42u);
  EXPECT_EQ(link->stats().parser.signature_replayed, 1u);
  EXPECT_EQ(link->stats().parser.signed_verified, 1u);
}
