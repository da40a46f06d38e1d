// The MAVLink link over UDP and TCP loopback (ports chosen free at run time) and over a serial line
// (a pseudo-terminal), the registry, endpoint errors, and the NED-to-ground transform.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "safeland/mavlink/codec.hpp"
#include "safeland/mavlink/ground_frame.hpp"
#include "safeland/mavlink/link.hpp"
#include "wait_for.hpp"

namespace ml = safeland::mavlink;
using ::testing::HasSubstr;
using namespace std::chrono_literals;

namespace {

using safeland::mavlink::testing::waitFor;

std::string errorOf(const std::string& endpoint) {
  try {
    ml::Link::open(endpoint);
  } catch (const ml::LinkError& e) {
    return e.what();
  }
  return "";
}

// A udpin link on a free loopback port and a udpout link to it.
struct Pair {
  std::shared_ptr<ml::Link> in;
  std::shared_ptr<ml::Link> out;
  Pair(const std::string& in_text = "udpin:127.0.0.1:0") {
    in = ml::Link::open(in_text);
    out = ml::Link::open("udpout:127.0.0.1:" + std::to_string(in->localPort()));
  }
};

// A TCP server on a free loopback port, as ArduPilot SITL or mavlink-router serve one: accepts one
// client at a time, sends and receives raw bytes.
class TcpServer {
 public:
  TcpServer() {
    listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t length = sizeof address;
    if (listen_fd_ < 0 || ::bind(listen_fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0 ||
        ::listen(listen_fd_, 4) != 0 || ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&address), &length) != 0)
      throw std::runtime_error("test TCP server: cannot listen on 127.0.0.1");
    port_ = ntohs(address.sin_port);
  }
  ~TcpServer() {
    dropClient();
    ::close(listen_fd_);
  }
  int port() const { return port_; }
  std::string endpoint() const { return "tcp:127.0.0.1:" + std::to_string(port_); }
  bool accept(std::chrono::milliseconds timeout = 3000ms) {
    pollfd in{listen_fd_, POLLIN, 0};
    if (::poll(&in, 1, static_cast<int>(timeout.count())) <= 0) return false;
    client_fd_ = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
    return client_fd_ >= 0;
  }
  void dropClient() {
    if (client_fd_ >= 0) ::close(client_fd_);
    client_fd_ = -1;
  }
  bool send(const ml::Message& message, std::uint8_t seq) {
    const auto bytes = ml::encode(message, seq, 1, 1);  // sysid 1, compid 1: an autopilot
    return ::send(client_fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(bytes.size());
  }
  /// Messages the client sent within `timeout`, parsed by the project's own stream parser.
  std::vector<ml::Received> receive(std::chrono::milliseconds timeout = 3000ms) {
    std::vector<ml::Received> got;
    const auto deadline = std::chrono::steady_clock::now() + timeout;
    std::uint8_t buffer[4096];
    while (got.empty() && std::chrono::steady_clock::now() < deadline) {
      pollfd in{client_fd_, POLLIN, 0};
      if (::poll(&in, 1, 50) <= 0) continue;
      const ssize_t n = ::read(client_fd_, buffer, sizeof buffer);
      if (n <= 0) break;
      for (auto& r : parser_.feed(buffer, static_cast<std::size_t>(n))) got.push_back(std::move(r));
    }
    return got;
  }

 private:
  int listen_fd_ = -1, client_fd_ = -1, port_ = 0;
  ml::Parser parser_;
};

}  // namespace

TEST(MavlinkEndpoint, ParsesEveryForm) {
  const auto a = ml::parseEndpoint("udpin:0.0.0.0:14540");
  EXPECT_EQ(a.kind, ml::Endpoint::Kind::kUdpIn);
  EXPECT_EQ(a.host, "0.0.0.0");
  EXPECT_EQ(a.port, 14540);
  const auto b = ml::parseEndpoint("udpout:127.0.0.1:14550");
  EXPECT_EQ(b.kind, ml::Endpoint::Kind::kUdpOut);
  EXPECT_EQ(b.port, 14550);
  const auto c = ml::parseEndpoint("serial:/dev/ttyACM0:921600");
  EXPECT_EQ(c.kind, ml::Endpoint::Kind::kSerial);
  EXPECT_EQ(c.device, "/dev/ttyACM0");
  EXPECT_EQ(c.baud, 921600);
  const auto d = ml::parseEndpoint("tcp:127.0.0.1:5760");
  EXPECT_EQ(d.kind, ml::Endpoint::Kind::kTcp);
  EXPECT_EQ(d.host, "127.0.0.1");
  EXPECT_EQ(d.port, 5760);
  const auto e = ml::parseEndpoint("tcpin:0.0.0.0:0");  // a server; port 0: the system picks
  EXPECT_EQ(e.kind, ml::Endpoint::Kind::kTcpIn);
  EXPECT_EQ(e.port, 0);
}

TEST(MavlinkEndpoint, BadStringsGiveErrorsNamingTheEndpoint) {
  EXPECT_THAT(errorOf("tcpout:127.0.0.1:5760"), HasSubstr("'tcpout:127.0.0.1:5760': unknown kind 'tcpout'"));
  EXPECT_THAT(errorOf("tcpin:5760"), HasSubstr("host or port missing (expected tcpin:HOST:PORT, e.g. tcpin:0.0.0.0:5760)"));
  EXPECT_THAT(errorOf("tcp:127.0.0.1"), HasSubstr("host or port missing (expected tcp:HOST:PORT, e.g. tcp:127.0.0.1:5760)"));
  EXPECT_THAT(errorOf("tcp:127.0.0.1:0"), HasSubstr("tcp needs a destination port above 0"));
  EXPECT_THAT(errorOf("14550"), HasSubstr("'14550': expected udpin:HOST:PORT"));
  EXPECT_THAT(errorOf("udpin:14540"), HasSubstr("'udpin:14540': host or port missing (expected udpin:HOST:PORT, e.g. udpin:0.0.0.0:14540)"));
  EXPECT_THAT(errorOf("udpout:127.0.0.1"), HasSubstr("'udpout:127.0.0.1': host or port missing"));
  EXPECT_THAT(errorOf("udpin::14540"), HasSubstr("the host is missing"));
  EXPECT_THAT(errorOf("udpout:127.0.0.1:port"), HasSubstr("port 'port' is not a number"));
  EXPECT_THAT(errorOf("udpout:127.0.0.1:70000"), HasSubstr("port 70000 is above 65535"));
  EXPECT_THAT(errorOf("udpout:127.0.0.1:0"), HasSubstr("udpout needs a destination port above 0"));
  EXPECT_THAT(errorOf("serial:/dev/ttyACM0"), HasSubstr("expected serial:DEVICE:BAUD"));
  EXPECT_THAT(errorOf("serial:/dev/ttyACM0:12345"), HasSubstr("baud rate 12345 is not supported"));
  EXPECT_THAT(errorOf("serial:/dev/safeland-no-such-tty:57600"),
              HasSubstr("'serial:/dev/safeland-no-such-tty:57600': cannot open /dev/safeland-no-such-tty: No such file"));
  EXPECT_THAT(errorOf("serial:/dev/null:57600"), HasSubstr("/dev/null is not a serial port"));
  EXPECT_THAT(errorOf("udpout:no-such-host.invalid:14550"), HasSubstr("cannot resolve host 'no-such-host.invalid'"));
}

TEST(MavlinkEndpoint, ParsesBracketedIpv6AndLeavesIpv4Alone) {
  const auto a = ml::parseEndpoint("udpin:[::]:14540");
  EXPECT_EQ(a.kind, ml::Endpoint::Kind::kUdpIn);
  EXPECT_EQ(a.host, "::");
  EXPECT_TRUE(a.ipv6);
  EXPECT_EQ(a.port, 14540);
  const auto b = ml::parseEndpoint("udpout:[::1]:14550");
  EXPECT_EQ(b.host, "::1");
  EXPECT_TRUE(b.ipv6);
  EXPECT_EQ(b.port, 14550);
  const auto c = ml::parseEndpoint("tcp:[fd00:0:0:1::2]:5760");
  EXPECT_EQ(c.kind, ml::Endpoint::Kind::kTcp);
  EXPECT_EQ(c.host, "fd00:0:0:1::2");
  EXPECT_EQ(c.port, 5760);
  EXPECT_TRUE(ml::parseEndpoint("tcpin:[::]:0").ipv6);
  const auto v4 = ml::parseEndpoint("udpin:0.0.0.0:14540");
  EXPECT_FALSE(v4.ipv6);
  EXPECT_EQ(v4.host, "0.0.0.0");
  EXPECT_FALSE(ml::parseEndpoint("udpout:localhost:14550").ipv6) << "a name stays IPv4, as before";
}

TEST(MavlinkEndpoint, MalformedIpv6GivesErrorsNamingTheEndpoint) {
  EXPECT_THAT(errorOf("udpin:[::1:14540"), HasSubstr("'udpin:[::1:14540': the IPv6 address has no closing ']'"));
  EXPECT_THAT(errorOf("udpin:[]:14540"), HasSubstr("the IPv6 address between [ and ] is empty"));
  EXPECT_THAT(errorOf("udpout:[::1]14550"), HasSubstr("':PORT' must follow ']'"));
  EXPECT_THAT(errorOf("udpout:[::1]"), HasSubstr("':PORT' must follow ']'"));
  EXPECT_THAT(errorOf("udpout:[::1]:"), HasSubstr("port is missing"));
  EXPECT_THAT(errorOf("udpout:[::1]:port"), HasSubstr("port 'port' is not a number"));
  EXPECT_THAT(errorOf("udpout:[::1]:70000"), HasSubstr("port 70000 is above 65535"));
  EXPECT_THAT(errorOf("udpout:[::1]:0"), HasSubstr("udpout needs a destination port above 0"));
  EXPECT_THAT(errorOf("udpout:[no-such-host]:14550"), HasSubstr("'no-such-host' is not an IPv6 address"));
  EXPECT_THAT(errorOf("udpout:[127.0.0.1]:14550"), HasSubstr("'127.0.0.1' is not an IPv6 address"));
  EXPECT_THAT(errorOf("udpout:::1:14550"), HasSubstr("host '::1': an IPv6 address goes in brackets"));
  EXPECT_THAT(errorOf("tcp:fe80::1:5760"), HasSubstr("e.g. tcp:[::1]:14550"));
  EXPECT_THAT(errorOf("udpin:::1]:14540"), HasSubstr("a ']' needs its '['"));
}

// A link-local address needs its interface: the zone after '%' (a name or a number), as getaddrinfo
// and `ping fe80::1%eth0` write it. The parser checks its text only (a pipeline written for the
// drone validates on a laptop without that interface); the interface is looked up at open.
TEST(MavlinkEndpoint, Ipv6LinkLocalWithAZoneIsParsedAndItsInterfaceLookedUpAtOpen) {
  const auto a = ml::parseEndpoint("udpin:[fe80::1%lo]:14540");
  EXPECT_EQ(a.kind, ml::Endpoint::Kind::kUdpIn);
  EXPECT_EQ(a.host, "fe80::1%lo");
  EXPECT_TRUE(a.ipv6);
  EXPECT_EQ(a.port, 14540);
  EXPECT_EQ(ml::parseEndpoint("tcp:[fe80::1%2]:5760").host, "fe80::1%2");
  EXPECT_EQ(ml::parseEndpoint("udpout:[ff02::1%eth0]:14550").host, "ff02::1%eth0");  // link-local multicast
  EXPECT_EQ(ml::parseEndpoint("udpin:[fe80::1%no-such-if0]:14540").host, "fe80::1%no-such-if0");
  EXPECT_THAT(errorOf("udpin:[fe80::1%]:14540"), HasSubstr("'udpin:[fe80::1%]:14540': zone '' is not a network interface name or number"));
  EXPECT_THAT(errorOf("udpin:[fe80::1%lo%lo]:14540"), HasSubstr("zone 'lo%lo' is not a network interface name"));
  EXPECT_THAT(errorOf("udpin:[fe80::1%abcdefghijklmnop]:14540"), HasSubstr("(up to 15 letters"));
  EXPECT_THAT(errorOf("udpin:[::1%lo]:14540"), HasSubstr("a zone (%lo) belongs to a link-local address (fe80::/10, ff02::/16), not to ::1"));
  EXPECT_THAT(errorOf("udpin:[fe80::g%lo]:14540"), HasSubstr("'fe80::g' is not an IPv6 address"));
  // An interface this machine does not have: refused when the link opens, naming it.
  EXPECT_THAT(errorOf("udpout:[fe80::1%safeland-nope]:14550"),
              HasSubstr("cannot resolve host 'fe80::1%safeland-nope' (IPv6): Name or service not known (zone 'safeland-nope': no "
                        "such network interface on this machine)"));
}

// A NUL in a YAML string ("\0") passed the parser: the C calls that open the link stop at it, so
// udpout:127.0.0.1<NUL>junk:14550 sent to 127.0.0.1 and serial:/dev/ttyACM0<NUL>x:57600 opened
// /dev/ttyACM0. Every control character is refused.
TEST(MavlinkEndpoint, ControlCharactersAreRefusedNamingTheirPlace) {
  std::string nul_host = "udpout:127.0.0.1junk:14550";
  nul_host.insert(16, 1, '\0');
  EXPECT_THAT(errorOf(nul_host),
              HasSubstr("'udpout:127.0.0.1\\x00junk:14550': control character 0x00 at byte 16 (an endpoint is printable text)"));
  std::string nul_device = "serial:/dev/ttyACM0x:57600";
  nul_device.insert(19, 1, '\0');
  EXPECT_THAT(errorOf(nul_device), HasSubstr("control character 0x00 at byte 19"));
  EXPECT_THAT(errorOf("udpin:0.0.0.0:14540\n"), HasSubstr("control character 0x0a at byte 19"));
  EXPECT_THAT(errorOf("tcp:host\tname:5760"), HasSubstr("'tcp:host\\x09name:5760': control character 0x09 at byte 8"));
}

namespace {
// Whether this machine has an IPv6 loopback (containers often run without one).
bool haveIpv6Loopback() {
  const int fd = ::socket(AF_INET6, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return false;
  sockaddr_in6 address{};
  address.sin6_family = AF_INET6;
  address.sin6_addr = in6addr_loopback;
  const bool ok = ::bind(fd, reinterpret_cast<const sockaddr*>(&address), sizeof address) == 0;
  ::close(fd);
  return ok;
}
}  // namespace

TEST(MavlinkLinkIpv6, UdpAndTcpOverTheIpv6Loopback) {
  if (!haveIpv6Loopback()) GTEST_SKIP() << "no IPv6 loopback (::1) on this machine; IPv6 endpoints not tested";
  auto in = ml::Link::open("udpin:[::1]:0");
  ASSERT_GT(in->localPort(), 0);
  auto out = ml::Link::open("udpout:[::1]:" + std::to_string(in->localPort()));
  ml::Heartbeat hb;
  hb.autopilot = 12;  // MAV_AUTOPILOT_PX4
  ASSERT_TRUE(out->send(hb));
  ASSERT_TRUE(waitFor([&] { return in->latest<ml::Heartbeat>().has_value(); }));
  EXPECT_EQ(in->latest<ml::Heartbeat>()->message.autopilot, 12);
  ml::StatusText text;  // the reply goes back to the IPv6 sender
  text.text = ml::toFixedString<50>("over ipv6");
  ASSERT_TRUE(in->send(text));
  ASSERT_TRUE(waitFor([&] { return out->latest<ml::StatusText>().has_value(); }));
  EXPECT_EQ(ml::fixedString(out->latest<ml::StatusText>()->message.text), "over ipv6");

  auto server = ml::Link::open("tcpin:[::1]:0");
  ASSERT_GT(server->localPort(), 0);
  auto client = ml::Link::open("tcp:[::1]:" + std::to_string(server->localPort()));
  ASSERT_TRUE(waitFor([&] { return server->stats().clients_accepted == 1; }));
  EXPECT_THAT(server->stats().client, HasSubstr("[::1]:"));
  ASSERT_TRUE(waitFor([&] { return client->send(hb) && server->latest<ml::Heartbeat>().has_value(); }));
  EXPECT_EQ(server->latest<ml::Heartbeat>()->message.autopilot, 12);
}

TEST(MavlinkLinkIpv6, WildcardHearsIpv4Senders) {
  if (!haveIpv6Loopback()) GTEST_SKIP() << "no IPv6 loopback (::1) on this machine; IPv6 endpoints not tested";
  auto in = ml::Link::open("udpin:[::]:0");
  auto v4 = ml::Link::open("udpout:127.0.0.1:" + std::to_string(in->localPort()));
  auto v6 = ml::Link::open("udpout:[::1]:" + std::to_string(in->localPort()));
  ASSERT_TRUE(v4->send(ml::Heartbeat{}));
  ASSERT_TRUE(waitFor([&] { return in->stats().parser.messages == 1; }));
  ASSERT_TRUE(in->send(ml::Heartbeat{}));  // back to the IPv4 sender, through its mapped address
  ASSERT_TRUE(waitFor([&] { return v4->latest<ml::Heartbeat>().has_value(); }));
  ASSERT_TRUE(v6->send(ml::Heartbeat{}));
  ASSERT_TRUE(waitFor([&] { return in->stats().parser.messages == 2; }));
}

TEST(MavlinkLink, BindFailureNamesTheEndpoint) {
  auto first = ml::Link::open("udpin:127.0.0.1:0");
  const std::string taken = "udpin:0.0.0.0:" + std::to_string(first->localPort());  // another string, same port
  EXPECT_THAT(errorOf(taken), HasSubstr("'" + taken + "': cannot bind 0.0.0.0:" + std::to_string(first->localPort())));
}

TEST(MavlinkLink, SameEndpointStringGivesTheSameLink) {
  auto a = ml::Link::open("udpin:127.0.0.1:0");
  auto b = ml::Link::open("udpin:127.0.0.1:0");
  EXPECT_EQ(a.get(), b.get());
  auto out1 = ml::Link::open("udpout:127.0.0.1:" + std::to_string(a->localPort()));
  auto out2 = ml::Link::open("udpout:127.0.0.1:" + std::to_string(a->localPort()));
  EXPECT_EQ(out1.get(), out2.get());
  ml::LinkOptions other;
  other.component_id = 190;
  EXPECT_THROW(ml::Link::open("udpin:127.0.0.1:0", other), ml::LinkError);
  // Once nobody holds it, the endpoint opens afresh.
  const ml::Link* old = a.get();
  a.reset();
  b.reset();
  auto c = ml::Link::open("udpin:127.0.0.1:0");
  EXPECT_NE(c->localPort(), 0);
  (void)old;
}

TEST(MavlinkLink, TwoLinksExchangeFramesAndKeepTelemetry) {
  Pair p;
  // udpin knows no peer until something arrives.
  EXPECT_FALSE(p.in->send(ml::Heartbeat{}));
  EXPECT_EQ(p.in->stats().send_no_peer, 1u);

  // The "autopilot" (udpout side, explicit sysid would be nicer, but its frames carry sysid 1).
  ml::Heartbeat hb;
  hb.type = 2;       // MAV_TYPE_QUADROTOR
  hb.autopilot = 12;  // MAV_AUTOPILOT_PX4
  ml::LocalPositionNed pos;
  pos.time_boot_ms = 1000;
  pos.x = 10.0f;
  pos.y = 5.0f;
  pos.z = -20.0f;
  ml::Attitude att;
  att.yaw = 0.5f;
  const auto before = std::chrono::steady_clock::now();
  ASSERT_TRUE(p.out->send(hb));
  ASSERT_TRUE(p.out->send(pos));
  ASSERT_TRUE(p.out->send(att));
  ASSERT_TRUE(waitFor([&] { return p.in->latest<ml::Attitude>().has_value(); }));
  const auto autopilot = p.in->autopilot();
  ASSERT_TRUE(autopilot);
  EXPECT_EQ(autopilot->sysid, 1);  // the udpout link had not heard an autopilot: sysid 1
  EXPECT_EQ(autopilot->compid, 191);
  const auto got = p.in->latest<ml::LocalPositionNed>();
  ASSERT_TRUE(got);
  EXPECT_EQ(got->message.z, -20.0f);
  EXPECT_GE(got->time.steady, before);
  EXPECT_LE(got->time.steady, std::chrono::steady_clock::now());
  EXPECT_EQ(got->header.seq, 1);
  EXPECT_EQ(p.in->history<ml::LocalPositionNed>().size(), 1u);
  EXPECT_FALSE(p.in->latest<ml::DistanceSensor>());

  // The in side replies to the last sender and follows the autopilot's system id.
  EXPECT_EQ(p.in->systemId(), 1);
  ml::StatusText text;
  text.text = ml::toFixedString<50>("hello");
  ASSERT_TRUE(p.in->send(text));
  ASSERT_TRUE(waitFor([&] { return p.out->latest<ml::StatusText>().has_value(); }));
  const auto reply = p.out->latest<ml::StatusText>();
  EXPECT_EQ(ml::fixedString(reply->message.text), "hello");
  EXPECT_EQ(reply->header.sysid, 1);
  EXPECT_EQ(reply->header.compid, 191);
  EXPECT_FALSE(p.out->autopilot());  // a companion's heartbeat would carry MAV_AUTOPILOT_INVALID

  const ml::LinkStats s = p.in->stats();
  EXPECT_EQ(s.parser.messages, 3u);
  EXPECT_EQ(s.parser.bytes_discarded, 0u);
  EXPECT_EQ(s.frames_sent, 1u);
  EXPECT_EQ(p.out->stats().frames_sent, 3u);
}

TEST(MavlinkLink, HistoryIsBoundedAndFiltersByTime) {
  ml::LinkOptions short_history;
  short_history.history_length = 5;
  auto in = ml::Link::open("udpin:127.0.0.1:0", short_history);
  auto out = ml::Link::open("udpout:127.0.0.1:" + std::to_string(in->localPort()));
  for (int i = 0; i < 8; ++i) {
    ml::DistanceSensor d;
    d.current_distance = static_cast<std::uint16_t>(100 + i);
    ASSERT_TRUE(out->send(d));
  }
  ASSERT_TRUE(waitFor([&] { return in->stats().parser.messages == 8; }));
  const auto h = in->history<ml::DistanceSensor>();
  ASSERT_EQ(h.size(), 5u);
  EXPECT_EQ(h.front().message.current_distance, 103);
  EXPECT_EQ(h.back().message.current_distance, 107);
  for (std::size_t i = 1; i < h.size(); ++i) EXPECT_GE(h[i].time.steady, h[i - 1].time.steady);
  EXPECT_TRUE(in->history<ml::DistanceSensor>(std::chrono::steady_clock::now() + 1h).empty());
}

TEST(MavlinkLink, GarbageIsCountedAndListenersSeeEveryMessage) {
  Pair p;
  int heard = 0;
  std::mutex m;
  const int id = p.in->addListener([&](const ml::Received& r, const ml::ReceiveTime&) {
    std::lock_guard<std::mutex> lock(m);
    if (std::holds_alternative<ml::Altitude>(r.message)) ++heard;
  });
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(p.out->send(ml::Altitude{}));
  ASSERT_TRUE(waitFor([&] { std::lock_guard<std::mutex> lock(m); return heard == 3; }));
  p.in->removeListener(id);
  ASSERT_TRUE(p.out->send(ml::Altitude{}));
  ASSERT_TRUE(waitFor([&] { return p.in->stats().parser.messages == 4; }));
  std::lock_guard<std::mutex> lock(m);
  EXPECT_EQ(heard, 3);
}

TEST(MavlinkLink, SendIsThreadSafe) {
  Pair p;
  constexpr int kThreads = 4, kEach = 25;  // few enough that loopback never drops one
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&] {
      for (int i = 0; i < kEach; ++i) p.out->send(ml::Heartbeat{});
    });
  for (auto& t : threads) t.join();
  EXPECT_EQ(p.out->stats().frames_sent, static_cast<std::uint64_t>(kThreads * kEach));
  ASSERT_TRUE(waitFor([&] { return p.in->stats().parser.messages == kThreads * kEach; }));
  const auto s = p.in->stats().parser;
  EXPECT_EQ(s.bad_crc, 0u);
  EXPECT_EQ(s.sequence_lost, 0u);  // one sequence counter, taken under the lock with the write
  EXPECT_EQ(s.sequence_reordered, 0u);
}

TEST(MavlinkGroundFrame, ConcreteCaseNorthEastUp) {
  const ml::GroundFrame f;  // ground at the origin's height
  const ml::GroundVector g = f.positionToGround({10.0, 5.0, -20.0});
  EXPECT_DOUBLE_EQ(g.x, 10.0);  // north
  EXPECT_DOUBLE_EQ(g.y, 5.0);   // east
  EXPECT_DOUBLE_EQ(g.z, 20.0);  // 20 m up
  ml::GroundFrame raised;
  raised.ground_down_m = 3.0;  // the ground 3 m below the origin
  EXPECT_DOUBLE_EQ(raised.positionToGround({10.0, 5.0, -20.0}).z, 23.0);
  const ml::GroundVector v = ml::GroundFrame::velocityToGround({1.0, 2.0, 0.5});  // sinking 0.5 m/s
  EXPECT_DOUBLE_EQ(v.x, 1.0);
  EXPECT_DOUBLE_EQ(v.y, 2.0);
  EXPECT_DOUBLE_EQ(v.z, -0.5);
  const double pi = std::acos(-1.0);
  EXPECT_DOUBLE_EQ(f.yawToGround(0.0), pi / 2);       // nose north: image u axis (right) east
  EXPECT_NEAR(f.yawToGround(pi / 2), pi, 1e-12);      // nose east: image right is south
  EXPECT_NEAR(f.yawToGround(-pi / 2), 0.0, 1e-12);    // nose west: image right is north
  ml::GroundFrame aligned;
  aligned.camera_yaw_rad = 0.0;
  EXPECT_DOUBLE_EQ(aligned.yawToGround(0.3), 0.3);
}

TEST(MavlinkGroundFrame, RoundTrips) {
  ml::GroundFrame f;
  f.ground_down_m = -1.75;
  for (double n : {-30.0, 0.0, 12.5})
    for (double d : {-40.0, -2.0, 3.0}) {
      const ml::NedVector p{n, -n / 3, d};
      const ml::NedVector back = f.positionToNed(f.positionToGround(p));
      EXPECT_DOUBLE_EQ(back.north, p.north);
      EXPECT_DOUBLE_EQ(back.east, p.east);
      EXPECT_NEAR(back.down, p.down, 1e-12);
      const ml::NedVector vb = ml::GroundFrame::velocityToNed(ml::GroundFrame::velocityToGround(p));
      EXPECT_DOUBLE_EQ(vb.down, p.down);
    }
  for (double yaw = -3.1; yaw < 3.14; yaw += 0.37) {
    EXPECT_NEAR(f.yawToNed(f.yawToGround(yaw)), yaw, 1e-12);
    const double g = f.yawToGround(yaw);
    EXPECT_GT(g, -std::acos(-1.0));
    EXPECT_LE(g, std::acos(-1.0));
  }
}

// ---- TIMESYNC ---------------------------------------------------------------------------------------

namespace {
constexpr std::int64_t kMs = 1000000;  // ns
}

// The estimate from answers with known delays: symmetric legs give the offset exactly; an
// asymmetric path is off by half the difference of its legs, the protocol's bound.
TEST(MavlinkTimeSync, OffsetFromAnswersAndTheHalfRoundTripBound) {
  const std::int64_t offset = 123456789012LL;  // the remote clock is 123.456789012 s ahead
  ml::TimeSync sync;
  std::int64_t now = 1000 * kMs;
  EXPECT_FALSE(sync.status(now).valid);
  EXPECT_THAT(sync.status(now).reason, HasSubstr("no TIMESYNC answer"));
  for (int i = 0; i < 4; ++i, now += 100 * kMs)
    EXPECT_EQ(sync.addSample(now, now + 1 * kMs + offset, now + 2 * kMs), ml::TimeSync::Verdict::kAccepted);
  EXPECT_FALSE(sync.status(now).valid) << "4 of 5 samples";
  EXPECT_FALSE(sync.toLocalNs(offset, now));
  sync.addSample(now, now + 1 * kMs + offset, now + 2 * kMs);
  ml::TimeSyncStatus s = sync.status(now);
  ASSERT_TRUE(s.valid) << s.reason;
  EXPECT_EQ(s.offset_ns, offset);
  EXPECT_EQ(*sync.toLocalNs(offset + 5 * kMs, now), 5 * kMs);
  EXPECT_NEAR(s.last_rtt_s, 0.002, 1e-12);

  ml::TimeSync asymmetric;
  for (int i = 0; i < 10; ++i, now += 100 * kMs)  // 1 ms out, 3 ms back
    asymmetric.addSample(now, now + 1 * kMs + offset, now + 4 * kMs);
  EXPECT_EQ(asymmetric.status(now).offset_ns, offset - 1 * kMs);
}

TEST(MavlinkTimeSync, SlowAnswersAreRejectedAndAClockJumpRestartsTheEstimate) {
  const std::int64_t offset = -5000 * kMs;  // the autopilot booted 5 s after us
  ml::TimeSync sync;
  std::int64_t now = 60000 * kMs;
  auto answer = [&](std::int64_t remote_offset, std::int64_t rtt) {
    const auto v = sync.addSample(now, now + rtt / 2 + remote_offset, now + rtt);
    now += 100 * kMs;
    return v;
  };
  for (int i = 0; i < 10; ++i) answer(offset, 1 * kMs);
  EXPECT_EQ(answer(offset + 50 * kMs, 20 * kMs), ml::TimeSync::Verdict::kHighRtt);  // 20 ms round trip
  ml::TimeSyncStatus s = sync.status(now);
  EXPECT_EQ(s.rejected_rtt, 1u);
  EXPECT_EQ(s.offset_ns, offset);
  EXPECT_NEAR(s.min_rtt_s, 0.001, 1e-12);
  // A lone outlier 1 s off is not used; five in a row (the autopilot rebooted) restart the estimate.
  EXPECT_EQ(answer(offset + 1000 * kMs, 1 * kMs), ml::TimeSync::Verdict::kHighDeviation);
  EXPECT_EQ(answer(offset, 1 * kMs), ml::TimeSync::Verdict::kAccepted);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(answer(7 * kMs, 1 * kMs), ml::TimeSync::Verdict::kHighDeviation);
  EXPECT_EQ(answer(7 * kMs, 1 * kMs), ml::TimeSync::Verdict::kReset);
  EXPECT_FALSE(sync.status(now).valid);
  for (int i = 0; i < 5; ++i) answer(7 * kMs, 1 * kMs);
  s = sync.status(now);
  ASSERT_TRUE(s.valid) << s.reason;
  EXPECT_EQ(s.offset_ns, 7 * kMs);
  EXPECT_EQ(s.resets, 1u);
  EXPECT_EQ(s.rejected_deviation, 6u);
  // Without a usable answer for valid_for_s (5 s) the estimate expires.
  EXPECT_FALSE(sync.status(now + 6000 * kMs).valid);
  EXPECT_THAT(sync.status(now + 6000 * kMs).reason, HasSubstr("no usable answer"));
  EXPECT_EQ(sync.addSample(now, now, now - 1), ml::TimeSync::Verdict::kBadTimes);
}

// Noise on the remote's stamps averages out: 200 answers with +-2 ms of uniform noise.
TEST(MavlinkTimeSync, NoiseIsAveraged) {
  const std::int64_t offset = 42 * kMs;
  ml::TimeSync sync;
  std::int64_t now = 0;
  std::uint32_t state = 12345;
  for (int i = 0; i < 200; ++i, now += 100 * kMs) {
    state = state * 1664525u + 1013904223u;
    const std::int64_t noise = static_cast<std::int64_t>((state >> 8) % (4 * kMs)) - 2 * kMs;
    sync.addSample(now, now + kMs / 2 + offset + noise, now + kMs);
  }
  // Exponential average with gain 0.05 over uniform noise of sd 1.15 ms: sd of the estimate
  // 1.15 ms * sqrt(0.05 / 1.95) = 0.18 ms; 0.75 ms is four of them.
  EXPECT_NEAR(static_cast<double>(sync.status(now).offset_ns - offset) / kMs, 0.0, 0.75);
}

// Two links: the one playing the autopilot answers TIMESYNC by itself (every link does), on the same
// steady clock, so the offset is about zero and the round trip that of UDP loopback.
TEST(MavlinkLink, TimeSyncBetweenTwoLinksInOneProcess) {
  auto companion = ml::Link::open("udpin:127.0.0.1:0");
  ml::LinkOptions as_autopilot;
  as_autopilot.system_id = 1;
  as_autopilot.component_id = 1;
  as_autopilot.history_length = 16;
  auto autopilot = ml::Link::open("udpout:127.0.0.1:" + std::to_string(companion->localPort()), as_autopilot);
  EXPECT_THAT(companion->timeSync().reason, HasSubstr("not enabled"));
  companion->enableTimeSync(50.0);
  ml::Heartbeat hb;
  hb.type = 2, hb.autopilot = 12;
  const auto end = std::chrono::steady_clock::now() + 5s;
  while (!companion->timeSync().valid && std::chrono::steady_clock::now() < end) {
    autopilot->send(hb);
    std::this_thread::sleep_for(20ms);
  }
  const ml::TimeSyncStatus s = companion->timeSync();
  ASSERT_TRUE(s.valid) << s.reason;
  EXPECT_GE(s.requests_sent, 5u);
  EXPECT_GE(s.accepted, 5u);
  // The same clock on both sides: the offset is the asymmetry of loopback, bounded by rtt/2 <= 5 ms.
  EXPECT_LE(std::abs(static_cast<double>(s.offset_ns)) * 1e-9, s.min_rtt_s / 2 + 0.005);
  EXPECT_GE(autopilot->timeSync().requests_answered, s.samples);
  const auto now = std::chrono::steady_clock::now();
  const auto mapped = companion->autopilotToSteady(std::chrono::duration_cast<std::chrono::nanoseconds>(now.time_since_epoch()).count());
  ASSERT_TRUE(mapped);
  EXPECT_LT(std::abs(std::chrono::duration<double>(*mapped - now).count()), 0.01);
}

TEST(MavlinkTcp, RefusedConnectionNamesTheEndpointAndTheServer) {
  int port = 0;
  {
    TcpServer closed;  // a port that was free a moment ago and has no listener now
    port = closed.port();
  }
  const std::string endpoint = "tcp:127.0.0.1:" + std::to_string(port);
  EXPECT_THAT(errorOf(endpoint), HasSubstr("'" + endpoint + "': cannot connect to 127.0.0.1:" + std::to_string(port) + ": Connection refused"));
}

// The link as a TCP client: telemetry from the server is parsed and kept, what the link sends
// reaches the server whole, and when the server drops the connection the link says so and
// reconnects by itself within about a second, after which telemetry flows again.
TEST(MavlinkTcp, ExchangesFramesWithAServerAndReconnectsWhenItDropsTheConnection) {
  TcpServer server;
  auto link = ml::Link::open(server.endpoint());
  ASSERT_TRUE(server.accept());
  ml::Heartbeat hb;
  hb.type = 2;        // MAV_TYPE_QUADROTOR
  hb.autopilot = 3;   // MAV_AUTOPILOT_ARDUPILOTMEGA
  ml::LocalPositionNed pos;
  pos.time_boot_ms = 1000;
  pos.z = -20.0f;
  ASSERT_TRUE(server.send(hb, 0));
  ASSERT_TRUE(server.send(pos, 1));
  ASSERT_TRUE(waitFor([&] { return link->latest<ml::LocalPositionNed>().has_value(); }));
  ASSERT_TRUE(link->autopilot());
  EXPECT_EQ(link->autopilot()->sysid, 1);
  EXPECT_EQ(link->latest<ml::LocalPositionNed>()->message.z, -20.0f);

  ml::StatusText text;
  text.text = ml::toFixedString<50>("over tcp");
  ASSERT_TRUE(link->send(text));
  const auto got = server.receive();
  ASSERT_EQ(got.size(), 1u);
  ASSERT_TRUE(std::holds_alternative<ml::StatusText>(got[0].message));
  EXPECT_EQ(ml::fixedString(std::get<ml::StatusText>(got[0].message).text), "over tcp");
  EXPECT_EQ(got[0].header.sysid, 1);  // follows the autopilot's system id

  server.dropClient();
  ASSERT_TRUE(waitFor([&] { return link->stats().last_error.find("closed the connection") != std::string::npos; }))
      << link->stats().last_error;
  EXPECT_THAT(link->stats().last_error, HasSubstr("'" + server.endpoint() + "': 127.0.0.1:" + std::to_string(server.port()) +
                                                   " closed the connection; reconnecting every second"));
  ASSERT_TRUE(server.accept(4000ms)) << "the link did not reconnect";
  ASSERT_TRUE(waitFor([&] { return link->stats().reopens == 1u; }));
  ml::Attitude att;
  att.yaw = 0.5f;
  ASSERT_TRUE(server.send(att, 2));
  ASSERT_TRUE(waitFor([&] { return link->latest<ml::Attitude>().has_value(); }));
  EXPECT_EQ(link->latest<ml::Attitude>()->message.yaw, 0.5f);
  EXPECT_EQ(link->stats().parser.messages, 3u);
  EXPECT_EQ(link->stats().parser.bytes_discarded, 0u);
}

// Signing on a link: what a signed link sends verifies at a peer with the key, a peer with another
// key or none is ignored (counted), and a link shared by two plugins must agree on the key.
TEST(MavlinkLink, SignedLinksTalkAndIgnoreOthers) {
  ml::LinkOptions signed_options;
  signed_options.signing = ml::SigningOptions{ml::signingKeyFromPassphrase("safeland"), 1, false};
  auto in = ml::Link::open("udpin:127.0.0.1:0", signed_options);
  const std::string to_in = "udpout:127.0.0.1:" + std::to_string(in->localPort());

  ml::LinkOptions peer_options;
  peer_options.signing = ml::SigningOptions{ml::signingKeyFromPassphrase("safeland"), 9, false};
  auto peer = ml::Link::open(to_in, peer_options);
  ml::Attitude att;
  att.yaw = 0.25f;
  ASSERT_TRUE(peer->send(att));
  ASSERT_TRUE(waitFor([&] { return in->latest<ml::Attitude>().has_value(); }));
  EXPECT_EQ(in->latest<ml::Attitude>()->message.yaw, 0.25f);
  // The reply is signed too: the peer, holding the key, takes it.
  ASSERT_TRUE(in->send(ml::Heartbeat{}));
  ASSERT_TRUE(waitFor([&] { return peer->latest<ml::Heartbeat>().has_value(); }));
  EXPECT_EQ(peer->stats().parser.signed_verified, 1u);

  // An unsigned sender, then one with another key: nothing delivered, each counted.
  const std::string other_sender = "udpout:localhost:" + std::to_string(in->localPort());
  ml::LocalPositionNed pos;
  pos.z = -5.0f;
  auto unsigned_peer = ml::Link::open(other_sender);
  ASSERT_TRUE(unsigned_peer->send(pos));
  ASSERT_TRUE(waitFor([&] { return in->stats().parser.unsigned_rejected >= 1; }));
  unsigned_peer.reset();  // the endpoint's link closes with its last holder
  ml::LinkOptions other_key;
  other_key.signing = ml::SigningOptions{ml::signingKeyFromPassphrase("another"), 9, false};
  auto impostor = ml::Link::open(other_sender, other_key);
  ASSERT_TRUE(impostor->send(pos));
  ASSERT_TRUE(waitFor([&] { return in->stats().parser.bad_signature >= 1; }));
  EXPECT_FALSE(in->latest<ml::LocalPositionNed>());
  EXPECT_EQ(in->stats().parser.signed_verified, 1u);

  // A second holder of the same endpoint with another signing setting is refused, naming why.
  try {
    ml::Link::open(to_in);
    ADD_FAILURE() << "a shared link opened with other signing options";
  } catch (const ml::LinkError& e) {
    EXPECT_THAT(e.what(), HasSubstr("signing on, link id 9"));
  }
}

// tcpin: a TCP server (what a ground station or MAVProxy connects to). Here the client is this
// project's own tcp: link in the same process; a raw socket test of the framing is above.
TEST(MavlinkTcp, ServerTakesOneClientAtATimeAndWaitsForTheNextWhenItLeaves) {
  auto server = ml::Link::open("tcpin:127.0.0.1:0");
  ASSERT_GT(server->localPort(), 0);
  EXPECT_FALSE(server->send(ml::Heartbeat{}));  // nobody connected yet: not sent, counted
  EXPECT_EQ(server->stats().send_no_peer, 1u);
  const std::string to_server = "tcp:127.0.0.1:" + std::to_string(server->localPort());
  {
    ml::LinkOptions as_autopilot;
    as_autopilot.system_id = 1;
    as_autopilot.component_id = 1;
    auto client = ml::Link::open(to_server, as_autopilot);
    ml::LocalPositionNed pos;
    pos.z = -12.0f;
    ASSERT_TRUE(waitFor([&] { return server->stats().clients_accepted == 1u; }));
    ASSERT_TRUE(client->send(pos));
    ASSERT_TRUE(waitFor([&] { return server->latest<ml::LocalPositionNed>().has_value(); }));
    EXPECT_EQ(server->latest<ml::LocalPositionNed>()->message.z, -12.0f);
    ml::StatusText text;
    text.text = ml::toFixedString<50>("to the client");
    ASSERT_TRUE(server->send(text));
    ASSERT_TRUE(waitFor([&] { return client->latest<ml::StatusText>().has_value(); }));
    EXPECT_EQ(ml::fixedString(client->latest<ml::StatusText>()->message.text), "to the client");
  }  // the client goes away
  ASSERT_TRUE(waitFor([&] { return server->stats().last_error.find("waiting for the next client") != std::string::npos; }))
      << server->stats().last_error;
  EXPECT_THAT(server->stats().last_error, HasSubstr("client 127.0.0.1:"));
  EXPECT_FALSE(server->send(ml::Heartbeat{}));
  EXPECT_EQ(server->stats().send_no_peer, 2u);

  auto next = ml::Link::open(to_server);
  ASSERT_TRUE(waitFor([&] { return server->stats().clients_accepted == 2u; }));
  ml::Attitude att;
  att.yaw = -0.5f;
  ASSERT_TRUE(next->send(att));
  ASSERT_TRUE(waitFor([&] { return server->latest<ml::Attitude>().has_value(); }));
  EXPECT_EQ(server->latest<ml::Attitude>()->message.yaw, -0.5f);
  EXPECT_EQ(server->stats().parser.bytes_discarded, 0u);
  EXPECT_EQ(server->stats().send_errors, 0u);
}

TEST(MavlinkTcp, ServerOnAPortInUseNamesIt) {
  auto first = ml::Link::open("tcpin:127.0.0.1:0");
  const std::string taken = "tcpin:localhost:" + std::to_string(first->localPort());
  EXPECT_THAT(errorOf(taken), HasSubstr("'" + taken + "': cannot listen on localhost:" + std::to_string(first->localPort())));
}

// serial:DEVICE:BAUD carries MAVLink both ways. A pseudo-terminal stands in for the autopilot's USB
// or telemetry-radio port: its slave side is the "device" the link opens (raw 8N1, exclusive), the
// master side is the autopilot, which writes telemetry frames and reads what the link sends.
TEST(MavlinkSerial, ExchangesFramesThroughAPseudoTerminal) {
  const int master = ::posix_openpt(O_RDWR | O_NOCTTY);
  if (master < 0) GTEST_SKIP() << "no pseudo-terminals here (posix_openpt: " << std::strerror(errno) << ")";
  ASSERT_EQ(::grantpt(master), 0);
  ASSERT_EQ(::unlockpt(master), 0);
  const std::string device = ::ptsname(master);
  termios raw{};
  ASSERT_EQ(::tcgetattr(master, &raw), 0);
  ::cfmakeraw(&raw);
  ASSERT_EQ(::tcsetattr(master, TCSANOW, &raw), 0);
  {
    const auto link = ml::Link::open("serial:" + device + ":57600");
    // The autopilot's telemetry, with a little garbage before it (a radio link's noise).
    ml::LocalPositionNed pos;
    pos.x = 3.0f;
    pos.z = -12.5f;
    ml::Heartbeat hb;
    hb.type = 2;
    hb.autopilot = 12;
    std::vector<std::uint8_t> bytes = {0x00, 0x13, 0x37};
    for (const ml::Message& m : {ml::Message{hb}, ml::Message{pos}}) {
      const auto frame = ml::encode(m, 0, 1, 1);
      bytes.insert(bytes.end(), frame.begin(), frame.end());
    }
    ASSERT_EQ(::write(master, bytes.data(), bytes.size()), static_cast<ssize_t>(bytes.size()));
    ASSERT_TRUE(waitFor([&] { return link->latest<ml::LocalPositionNed>().has_value(); }));
    EXPECT_EQ(link->latest<ml::LocalPositionNed>()->message.z, -12.5f);
    EXPECT_EQ(link->stats().parser.bytes_discarded, 3u);
    ASSERT_TRUE(link->autopilot());

    // What the link sends arrives on the autopilot's side of the wire, whole.
    ml::StatusText text;
    text.text = ml::toFixedString<50>("over the wire");
    ASSERT_TRUE(link->send(text)) << link->stats().last_error;
    ml::Parser parser;
    std::optional<ml::StatusText> heard;
    ASSERT_TRUE(waitFor([&] {
      std::uint8_t buffer[512];
      pollfd pfd{master, POLLIN, 0};
      if (::poll(&pfd, 1, 10) <= 0) return false;
      const ssize_t n = ::read(master, buffer, sizeof buffer);
      if (n > 0)
        parser.feed(buffer, static_cast<std::size_t>(n), [&](const ml::Received& r) {
          if (const auto* t = std::get_if<ml::StatusText>(&r.message)) heard = *t;
        });
      return heard.has_value();
    }));
    EXPECT_EQ(ml::fixedString(heard->text), "over the wire");

    // The port is opened once per process: a second open of the same device is the same link.
    EXPECT_EQ(ml::Link::open("serial:" + device + ":57600"), link);
  }
  ::close(master);
}
