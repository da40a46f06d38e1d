#pragma once
/// A MAVLink link: one connection (UDP, TCP or serial) per endpoint in the process, shared by every
/// plugin that opens the same endpoint (the live source reads its telemetry, the MAVLink sink sends
/// on it). POSIX sockets and termios only. See framework/mavlink/README.md ("The link").
///
///   auto link = safeland::mavlink::Link::open("udpin:0.0.0.0:14540");   // throws LinkError
///   if (auto pos = link->latest<LocalPositionNed>()) { pos->message.z; pos->time.steady; }
///   for (const auto& a : link->history<Attitude>()) { ... }               // oldest first
///   link->send(heartbeat);                                                // thread-safe
///
/// Endpoints:
///   udpin:HOST:PORT    bind HOST:PORT and listen; replies go to the last sender (nothing is
///                      sent before a first datagram arrives: send() returns false, counted).
///                      PORT 0 lets the system choose a free port (localPort() tells which).
///   HOST               an IPv4 address or a name (resolved to IPv4), or an IPv6 literal in
///                      brackets: udpin:[::]:14540 (IPv6 and IPv4 both: the socket is dual-stack),
///                      udpout:[::1]:14550, tcp:[fe80::1%eth0]:5760.
///   udpout:HOST:PORT   send to HOST:PORT from an ephemeral local port; datagrams from anyone
///                      arriving on that port are read (the autopilot's replies).
///   tcp:HOST:PORT      a TCP client (ArduPilot SITL and mavlink-router serve tcp:127.0.0.1:5760):
///                      connected within 1 s at open (a refused or silent server is a LinkError); a
///                      connection the server closes or that fails is reconnected every second.
///   tcpin:HOST:PORT    a TCP server (e.g. for a ground station or MAVProxy to connect to): listens
///                      at open, one client at a time (a new client replaces the connected one);
///                      nothing is sent while no client is connected (send() false, counted).
///                      PORT 0 lets the system choose (localPort()).
///   serial:DEVICE:BAUD termios raw 8N1, no flow control, opened exclusively (TIOCEXCL); a device
///                      that fails (unplugged) is closed and reopened every second.
#include <array>
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <type_traits>
#include <variant>
#include <vector>

#include "safeland/mavlink/codec.hpp"
#include "safeland/mavlink/messages.hpp"
#include "safeland/mavlink/signing.hpp"
#include "safeland/mavlink/timesync.hpp"

namespace safeland::mavlink {

/// A bad endpoint string, or a transport that cannot be opened; the message names the endpoint.
class LinkError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A parsed endpoint string.
struct Endpoint {
  enum class Kind { kUdpIn, kUdpOut, kSerial, kTcp, kTcpIn };
  Kind kind = Kind::kUdpOut;
  std::string text;    ///< as given
  std::string host;    ///< udp, tcp: host name or dotted IPv4 address, or (ipv6) the IPv6 literal without brackets
  bool ipv6 = false;   ///< udp, tcp: the host was a bracketed IPv6 literal ([::1])
  int port = 0;        ///< udp, tcp: 0..65535 (0 only for udpin and tcpin)
  std::string device;  ///< serial: device path
  int baud = 0;        ///< serial
};
/// Parses "udpin:HOST:PORT", "udpout:HOST:PORT", "tcp:HOST:PORT" (a client, e.g. ArduPilot SITL's
/// tcp:127.0.0.1:5760), "tcpin:HOST:PORT" (a server) or "serial:DEVICE:BAUD"; HOST is an IPv4
/// address or name, or an IPv6 literal in brackets ("udpin:[::]:14540", "udpout:[::1]:14550").
/// A link-local IPv6 literal takes its interface as a zone: "udpin:[fe80::1%eth0]:14540" (a name
/// or a number; the interface is looked up when the link opens). Checks the text alone: opens no
/// socket, resolves nothing. Throws LinkError naming the string and what is wrong with it (a
/// missing ']', an IPv6 address without brackets, a bad zone, a bad port, a control character).
Endpoint parseEndpoint(const std::string& text);

/// When a message arrived: both clocks, read right after the bytes came out of the socket/device.
struct ReceiveTime {
  std::chrono::steady_clock::time_point steady{};
  std::chrono::system_clock::time_point system{};
};

/// A received message of type M with its header (sender sysid/compid, sequence) and arrival time.
template <class M>
struct Stamped {
  M message;
  FrameHeader header;
  ReceiveTime time;
};

/// The autopilot this link talks to: the first sender of a HEARTBEAT whose `autopilot` field is not
/// MAV_AUTOPILOT_INVALID (8; ground stations and companion components send 8). Kept for the link's
/// life; `heartbeat`/`time` are that sender's latest heartbeat.
struct AutopilotInfo {
  std::uint8_t sysid = 0;
  std::uint8_t compid = 0;
  Heartbeat heartbeat;
  ReceiveTime time;
};

struct LinkStats {
  ParserStats parser;              ///< everything received, see codec.hpp
  std::uint64_t reads = 0;         ///< datagrams, or reads of a serial device or TCP connection
  std::uint64_t receive_errors = 0;
  std::uint64_t frames_sent = 0;
  std::uint64_t bytes_sent = 0;
  std::uint64_t send_errors = 0;   ///< a frame that could not be written whole
  std::uint64_t send_no_peer = 0;  ///< udpin: frames not sent since nobody has sent to us yet; tcpin: no client connected
  std::uint64_t reopens = 0;       ///< serial, tcp: device reopened or server reconnected after a failure
  std::uint64_t clients_accepted = 0;  ///< tcpin: connections accepted
  std::string client;              ///< tcpin: the latest client's HOST:PORT
  std::string last_error;          ///< the latest transport error, with the endpoint; empty if none
};

struct LinkOptions {
  /// Our system id. 0 (default): the MAVLink convention for a companion computer, the system id of
  /// the autopilot it serves, learnt from its HEARTBEAT (1, the usual autopilot id, until then).
  std::uint8_t system_id = 0;
  /// Our component id: MAV_COMP_ID_ONBOARD_COMPUTER (191).
  std::uint8_t component_id = 191;
  /// Entries kept per history message type (LOCAL_POSITION_NED, ATTITUDE, DISTANCE_SENSOR, ALTITUDE).
  std::size_t history_length = 512;
  /// MAVLink 2 message signing (signing.hpp): every frame sent is signed with this key and link id,
  /// and received frames are verified (unsigned ones dropped unless accept_unsigned). Unset: frames
  /// go out unsigned and signed ones received are dropped (their signature cannot be checked).
  std::optional<SigningOptions> signing;
  bool operator==(const LinkOptions& o) const {
    return system_id == o.system_id && component_id == o.component_id && history_length == o.history_length &&
           signing == o.signing;
  }
  bool operator!=(const LinkOptions& o) const { return !(*this == o); }
};

namespace detail {
template <class M, class... Ts>
constexpr std::size_t indexIn(const std::variant<Ts...>*) {
  constexpr bool same[] = {std::is_same_v<M, Ts>...};
  for (std::size_t i = 0; i < sizeof...(Ts); ++i)
    if (same[i]) return i;
  return sizeof...(Ts);
}
template <class M>
constexpr std::size_t messageIndex() {
  return indexIn<M>(static_cast<const Message*>(nullptr));
}
template <class M>
constexpr int historySlot() {
  if constexpr (std::is_same_v<M, LocalPositionNed>) return 0;
  if constexpr (std::is_same_v<M, Attitude>) return 1;
  if constexpr (std::is_same_v<M, DistanceSensor>) return 2;
  if constexpr (std::is_same_v<M, Altitude>) return 3;
  return -1;
}
}  // namespace detail

class Link {
  struct Private {};

 public:
  /// The link of `endpoint`, opened now or shared with whoever opened it before (the same string
  /// gives the same Link while anyone holds it; a serial device opens once whatever the spelling of
  /// its path). Throws LinkError for a bad string, a bind or open failure, a serial device already
  /// open at another baud rate, or options different from those the link was opened with.
  static std::shared_ptr<Link> open(const std::string& endpoint, const LinkOptions& options = {});

  Link(Private, Endpoint endpoint, LinkOptions options);
  ~Link();
  Link(const Link&) = delete;
  Link& operator=(const Link&) = delete;

  const Endpoint& endpoint() const { return endpoint_; }
  const LinkOptions& options() const { return options_; }
  /// udp, tcpin: the local port bound (useful with udpin:...:0 and tcpin:...:0); serial, tcp: 0.
  int localPort() const { return local_port_; }

  /// Encodes `message` (MAVLink 2, our sysid/compid, our sequence) and writes it. Thread-safe.
  /// False when it could not be sent (udpin without a peer yet, a socket or device error): counted
  /// in stats(), never thrown.
  bool send(const Message& message);
  /// Our system id as send() uses it now (see LinkOptions::system_id), and our component id.
  std::uint8_t systemId() const;
  std::uint8_t componentId() const { return options_.component_id; }

  /// The latest message of type M received (from any sender; header.sysid tells which).
  template <class M>
  std::optional<Stamped<M>> latest() const {
    std::lock_guard<std::mutex> lock(state_mutex_);
    const auto& slot = latest_[detail::messageIndex<M>()];
    if (!slot) return std::nullopt;
    return Stamped<M>{std::get<M>(slot->message), slot->header, slot->time};
  }
  /// The kept history of M (LocalPositionNed, Attitude, DistanceSensor or Altitude), oldest first,
  /// at most LinkOptions::history_length entries; only those received at or after `since`.
  template <class M>
  std::vector<Stamped<M>> history(std::chrono::steady_clock::time_point since = {}) const {
    constexpr int slot = detail::historySlot<M>();
    static_assert(slot >= 0, "history is kept for LocalPositionNed, Attitude, DistanceSensor and Altitude");
    std::vector<Stamped<M>> out;
    std::lock_guard<std::mutex> lock(state_mutex_);
    for (const Entry& e : history_[slot])
      if (e.time.steady >= since) out.push_back({std::get<M>(e.message), e.header, e.time});
    return out;
  }
  /// The autopilot heard on this link, if any.
  std::optional<AutopilotInfo> autopilot() const;
  LinkStats stats() const;

  /// With signing: the timestamp of the last frame signed (0 before the first, or without signing).
  /// The link signs at least one more than this, and than the newest signed frame it accepted from
  /// the peer (the specification's rule, which also brings a companion computer whose clock lags
  /// up to the autopilot's time).
  std::uint64_t signingTimestamp() const;
  /// With signing: never sign below `timestamp` (the one a previous run stored; see
  /// stage_signing.hpp's SigningTimestampKeeper). Without signing: nothing.
  void advanceSigningTimestamp(std::uint64_t timestamp);
  /// With signing: the timestamp a previous run stored. Signs above it (advanceSigningTimestamp)
  /// and refuses, as replays, the first frames of streams not yet seen that are not newer than it
  /// (SignatureReplayGuard::restoreStored), from the next bytes received on. Without signing: nothing.
  void restoreSigningTimestamp(std::uint64_t stored);

  /// TIMESYNC (README, "TIMESYNC"). The link always answers the requests addressed to it (or
  /// broadcast): tc1 = its steady_clock time in ns at the request's arrival. enableTimeSync()
  /// also makes it ask the autopilot, `rate_hz` times a second once one is heard (the highest rate
  /// any holder asked for), and estimate the autopilot's clock offset from the answers.
  void enableTimeSync(double rate_hz);
  /// The estimate now, with the exchange's counters.
  TimeSyncStatus timeSync() const;
  /// A time on the autopilot's clock (ns, e.g. time_boot_ms * 1e6) on our steady clock; nothing
  /// while the estimate is not valid.
  std::optional<std::chrono::steady_clock::time_point> autopilotToSteady(std::int64_t autopilot_ns) const;

  /// Calls `callback` on the receive thread for every message received, after latest()/history()
  /// are updated. Keep it short; it must not call removeListener(). Returns an id for removeListener.
  using Listener = std::function<void(const Received&, const ReceiveTime&)>;
  int addListener(Listener callback);
  void removeListener(int id);

 private:
  struct Entry {
    Message message;
    FrameHeader header;
    ReceiveTime time;
  };
  void openTransport();  // throws LinkError
  void openTcp();        // throws LinkError
  void openTcpServer();  // throws LinkError
  void acceptClient();   // receive thread
  void closeTransport();
  std::string transportName() const;  ///< the serial device or HOST:PORT, for messages
  void run();
  void handleBytes(const std::uint8_t* data, std::size_t n, const ReceiveTime& time);
  void noteError(const std::string& what, bool receive);
  bool writeAll(const std::uint8_t* data, std::size_t n);

  Endpoint endpoint_;
  LinkOptions options_;
  int fd_ = -1;         // the socket, device or (tcpin) connected client
  int listen_fd_ = -1;  // tcpin
  int wake_[2] = {-1, -1};
  int local_port_ = 0;
  std::atomic<bool> stop_{false};

  mutable std::mutex send_mutex_;  // fd_ changes and writes, peer_, seq_
  std::array<std::uint8_t, 28> peer_{};  // udp: sockaddr_in or sockaddr_in6 of the destination
  std::uint32_t peer_length_ = 0;        // its socklen_t
  bool have_peer_ = false;
  std::uint8_t seq_ = 0;
  std::optional<Signer> signer_;  // with LinkOptions::signing

  mutable std::mutex state_mutex_;
  std::array<std::optional<Entry>, std::variant_size_v<Message>> latest_;
  std::array<std::deque<Entry>, 4> history_;
  std::optional<AutopilotInfo> autopilot_;
  LinkStats stats_;
  TimeSync timesync_;                       // under state_mutex_
  TimeSyncStatus timesync_counts_;          // the link's own TIMESYNC counters, under state_mutex_
  std::deque<std::int64_t> timesync_pending_;  // ts1 of our recent requests, under state_mutex_
  std::atomic<double> timesync_rate_hz_{0.0};
  std::chrono::steady_clock::time_point next_timesync_{};  // receive thread only
  void sendTimesyncRequest();  // receive thread

  std::mutex listener_mutex_;
  std::vector<std::pair<int, Listener>> listeners_;
  int next_listener_ = 1;

  Parser parser_;  // receive thread only
  std::atomic<std::uint64_t> restored_timestamp_{0};  // restoreSigningTimestamp(), applied to parser_ by the receive thread
  std::thread thread_;
};

}  // namespace safeland::mavlink
