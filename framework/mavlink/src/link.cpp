// The MAVLink link: transports (UDP in/out, TCP client, serial), the process-wide registry, the
// receive thread.
#include "safeland/mavlink/link.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <net/if.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <termios.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>

namespace safeland::mavlink {

static_assert(sizeof(sockaddr_in6) <= sizeof(std::array<std::uint8_t, 28>), "Link::peer_ holds a sockaddr_in6");

namespace {

constexpr std::uint8_t kAutopilotInvalid = 8;  // MAV_AUTOPILOT_INVALID (minimal.xml)
constexpr const char* kForms =
    "expected udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT (HOST an IPv4 address or name, or an IPv6 "
    "address in brackets: udpin:[::]:14540) or serial:DEVICE:BAUD";
constexpr int kTcpConnectTimeoutMs = 1000;

std::string errnoText(int err) { return std::strerror(err); }

int parseNumber(const std::string& text, const std::string& what, const std::string& endpoint, long max) {
  if (text.empty()) throw LinkError("MAVLink endpoint '" + endpoint + "': " + what + " is missing (" + kForms + ")");
  long value = 0;
  for (char c : text) {
    if (c < '0' || c > '9' || value > max)
      throw LinkError("MAVLink endpoint '" + endpoint + "': " + what + " '" + text + "' is not a number from 0 to " +
                      std::to_string(max));
    value = value * 10 + (c - '0');
  }
  if (value > max)
    throw LinkError("MAVLink endpoint '" + endpoint + "': " + what + " " + text + " is above " + std::to_string(max));
  return static_cast<int>(value);
}

speed_t baudConstant(int baud) {
  switch (baud) {
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    case 115200: return B115200;
    case 230400: return B230400;
    case 460800: return B460800;
    case 500000: return B500000;
    case 576000: return B576000;
    case 921600: return B921600;
    case 1000000: return B1000000;
    case 1152000: return B1152000;
    case 1500000: return B1500000;
    case 2000000: return B2000000;
    case 3000000: return B3000000;
    case 4000000: return B4000000;
    default: return 0;
  }
}

ReceiveTime now() { return {std::chrono::steady_clock::now(), std::chrono::system_clock::now()}; }

// A socket address of either family.
struct SocketAddress {
  sockaddr_storage storage{};
  socklen_t length = 0;
  const sockaddr* get() const { return reinterpret_cast<const sockaddr*>(&storage); }
  int family() const { return storage.ss_family; }
};

int portOf(const sockaddr_storage& a) {
  if (a.ss_family == AF_INET6) return ntohs(reinterpret_cast<const sockaddr_in6&>(a).sin6_port);
  return ntohs(reinterpret_cast<const sockaddr_in&>(a).sin_port);
}

// "HOST:PORT", with the IPv6 host in brackets as endpoints and URLs write it.
std::string hostPort(const std::string& host, int port, bool ipv6) {
  return (ipv6 ? "[" + host + "]" : host) + ":" + std::to_string(port);
}

// The endpoint's host and port as an address for sockets of `socket_type`: IPv4 for a plain host
// (names resolve to IPv4 only, as before IPv6 endpoints existed), IPv6 for a bracketed literal.
SocketAddress resolve(const Endpoint& e, int socket_type) {
  addrinfo hints{};
  hints.ai_family = e.ipv6 ? AF_INET6 : AF_INET;
  hints.ai_socktype = socket_type;
  if (e.ipv6) hints.ai_flags = AI_NUMERICHOST;  // a literal: never a name lookup
  addrinfo* found = nullptr;
  const int rc = ::getaddrinfo(e.host.c_str(), nullptr, &hints, &found);
  if (rc != 0 || !found) {
    // The parser checked the literal, so a zone that does not resolve names no interface here.
    const auto percent = e.host.find('%');
    throw LinkError("MAVLink endpoint '" + e.text + "': cannot resolve host '" + e.host + "' (" + (e.ipv6 ? "IPv6" : "IPv4") +
                    "): " + ::gai_strerror(rc) +
                    (e.ipv6 && percent != std::string::npos
                         ? " (zone '" + e.host.substr(percent + 1) + "': no such network interface on this machine)"
                         : ""));
  }
  SocketAddress address;
  address.length = std::min<socklen_t>(found->ai_addrlen, sizeof address.storage);
  std::memcpy(&address.storage, found->ai_addr, address.length);
  ::freeaddrinfo(found);
  const auto port = htons(static_cast<std::uint16_t>(e.port));
  if (e.ipv6) reinterpret_cast<sockaddr_in6&>(address.storage).sin6_port = port;
  else reinterpret_cast<sockaddr_in&>(address.storage).sin_port = port;
  return address;
}

// An IPv6 literal, optionally with a zone (fe80::1%eth0: the interface of a link-local address, by
// name or number), checked by its text alone: the zone's interface is looked up when the link
// opens, so a pipeline written for another machine still validates here, and nothing is opened.
void checkIpv6Literal(const std::string& host, const std::string& endpoint, const std::string& form) {
  const auto percent = host.find('%');
  const std::string address = host.substr(0, percent);
  in6_addr parsed{};
  if (::inet_pton(AF_INET6, address.c_str(), &parsed) != 1)
    throw LinkError("MAVLink endpoint '" + endpoint + "': '" + address + "' is not an IPv6 address" + form);
  if (percent == std::string::npos) return;
  const std::string zone = host.substr(percent + 1);
  const bool name_or_number = !zone.empty() && zone.size() < IF_NAMESIZE &&
                              std::all_of(zone.begin(), zone.end(), [](unsigned char c) {
                                return std::isalnum(c) || c == '.' || c == '_' || c == '-';
                              });
  if (!name_or_number)
    throw LinkError("MAVLink endpoint '" + endpoint + "': zone '" + zone + "' is not a network interface name or number (up to " +
                    std::to_string(IF_NAMESIZE - 1) + " letters, digits, '.', '_', '-'; e.g. [fe80::1%eth0])");
  if (!IN6_IS_ADDR_LINKLOCAL(&parsed) && !IN6_IS_ADDR_MC_LINKLOCAL(&parsed))
    throw LinkError("MAVLink endpoint '" + endpoint + "': a zone (%" + zone + ") belongs to a link-local address (fe80::/10, " +
                    "ff02::/16), not to " + address);
}

// An IPv6 socket that also serves IPv4 (as ::ffff:a.b.c.d) whatever net.ipv6.bindv6only says, so
// udpin:[::]:14540 hears an autopilot on either family.
void dualStack(int fd, int family) {
  if (family != AF_INET6) return;
  const int off = 0;
  ::setsockopt(fd, IPPROTO_IPV6, IPV6_V6ONLY, &off, sizeof off);
}

// Registry key: the endpoint string for UDP; the device (canonical path when it exists) for serial.
std::string registryKey(const Endpoint& e) {
  if (e.kind != Endpoint::Kind::kSerial) return e.text;
  std::error_code ec;
  const auto canonical = std::filesystem::canonical(e.device, ec);
  return "serial:" + (ec ? std::filesystem::path(e.device).lexically_normal().string() : canonical.string());
}

std::mutex& registryMutex() {
  static std::mutex m;
  return m;
}
std::map<std::string, std::weak_ptr<Link>>& registry() {
  static auto* r = new std::map<std::string, std::weak_ptr<Link>>();  // never destroyed: links may outlive statics
  return *r;
}

}  // namespace

Endpoint parseEndpoint(const std::string& text) {
  Endpoint e;
  e.text = text;
  // A control byte (a NUL above all: the C calls that open the link, and what(), stop there) is
  // refused, the endpoint quoted with each such byte written \xNN.
  const auto isControl = [](unsigned char c) { return c < 0x20 || c == 0x7f; };
  const auto control = std::find_if(text.begin(), text.end(), isControl);
  if (control != text.end()) {
    std::string printable;
    char code[8];
    for (unsigned char c : text) {
      std::snprintf(code, sizeof code, "\\x%02x", c);
      printable += isControl(c) ? std::string(code) : std::string(1, static_cast<char>(c));
    }
    std::snprintf(code, sizeof code, "0x%02x", static_cast<unsigned char>(*control));
    throw LinkError("MAVLink endpoint '" + printable + "': control character " + code + " at byte " +
                    std::to_string(control - text.begin()) + " (an endpoint is printable text)");
  }
  const auto colon = text.find(':');
  if (colon == std::string::npos) throw LinkError("MAVLink endpoint '" + text + "': " + kForms);
  const std::string scheme = text.substr(0, colon);
  const std::string rest = text.substr(colon + 1);
  const auto last = rest.rfind(':');
  if (scheme == "udpin" || scheme == "udpout" || scheme == "tcp" || scheme == "tcpin") {
    e.kind = scheme == "udpin"    ? Endpoint::Kind::kUdpIn
             : scheme == "udpout" ? Endpoint::Kind::kUdpOut
             : scheme == "tcp"    ? Endpoint::Kind::kTcp
                                  : Endpoint::Kind::kTcpIn;
    const char* example = scheme == "udpin"    ? ":0.0.0.0:14540)"
                          : scheme == "udpout" ? ":127.0.0.1:14550)"
                          : scheme == "tcp"    ? ":127.0.0.1:5760)"
                                               : ":0.0.0.0:5760)";
    std::string port_text;
    if (!rest.empty() && rest.front() == '[') {  // [IPV6]:PORT
      const std::string form = " (expected " + scheme + ":[IPV6]:PORT, e.g. " + scheme + ":[::1]:14550)";
      const auto close = rest.find(']');
      if (close == std::string::npos)
        throw LinkError("MAVLink endpoint '" + text + "': the IPv6 address has no closing ']'" + form);
      e.host = rest.substr(1, close - 1);
      e.ipv6 = true;
      if (e.host.empty()) throw LinkError("MAVLink endpoint '" + text + "': the IPv6 address between [ and ] is empty" + form);
      if (close + 1 >= rest.size() || rest[close + 1] != ':')
        throw LinkError("MAVLink endpoint '" + text + "': ':PORT' must follow ']'" + form);
      checkIpv6Literal(e.host, text, form);
      port_text = rest.substr(close + 2);
    } else {
      if (last == std::string::npos)
        throw LinkError("MAVLink endpoint '" + text + "': host or port missing (expected " + scheme + ":HOST:PORT, e.g. " +
                        scheme + example);
      e.host = rest.substr(0, last);
      if (e.host.empty())
        throw LinkError("MAVLink endpoint '" + text + "': the host is missing (expected " + scheme + ":HOST:PORT)");
      if (e.host.find_first_of(":[]") != std::string::npos)
        throw LinkError("MAVLink endpoint '" + text + "': host '" + e.host + "': an IPv6 address goes in brackets (" +
                        scheme + ":[IPV6]:PORT, e.g. " + scheme + ":[::1]:14550); a ']' needs its '['");
      port_text = rest.substr(last + 1);
    }
    e.port = parseNumber(port_text, "port", text, 65535);
    if (e.port == 0 && e.kind != Endpoint::Kind::kUdpIn && e.kind != Endpoint::Kind::kTcpIn)
      throw LinkError("MAVLink endpoint '" + text + "': " + scheme + " needs a destination port above 0");
    return e;
  }
  if (scheme == "serial") {
    e.kind = Endpoint::Kind::kSerial;
    if (last == std::string::npos || last == 0)
      throw LinkError("MAVLink endpoint '" + text + "': expected serial:DEVICE:BAUD, e.g. serial:/dev/ttyACM0:921600");
    e.device = rest.substr(0, last);
    e.baud = parseNumber(rest.substr(last + 1), "baud rate", text, 4000000);
    if (baudConstant(e.baud) == 0)
      throw LinkError("MAVLink endpoint '" + text + "': baud rate " + std::to_string(e.baud) +
                      " is not supported (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, "
                      "921600, 1000000, 1152000, 1500000, 2000000, 3000000, 4000000)");
    return e;
  }
  throw LinkError("MAVLink endpoint '" + text + "': unknown kind '" + scheme + "' (" + kForms + ")");
}

std::shared_ptr<Link> Link::open(const std::string& text, const LinkOptions& options) {
  const Endpoint endpoint = parseEndpoint(text);
  const std::string key = registryKey(endpoint);
  std::lock_guard<std::mutex> lock(registryMutex());
  auto& slot = registry()[key];
  if (auto existing = slot.lock()) {
    if (existing->endpoint_.kind == Endpoint::Kind::kSerial && existing->endpoint_.baud != endpoint.baud)
      throw LinkError("MAVLink endpoint '" + text + "': " + endpoint.device + " is already open at " +
                      std::to_string(existing->endpoint_.baud) + " baud (as '" + existing->endpoint_.text + "')");
    if (existing->options_ != options)
      throw LinkError("MAVLink endpoint '" + text + "' is already open with other link options (system id " +
                      std::to_string(existing->options_.system_id) + ", component id " +
                      std::to_string(existing->options_.component_id) + ", history " +
                      std::to_string(existing->options_.history_length) + ", signing " +
                      (existing->options_.signing ? "on, link id " + std::to_string(existing->options_.signing->link_id) +
                                                        (existing->options_.signing->accept_unsigned ? ", unsigned accepted" : "")
                                                  : std::string("off")) +
                      "; a shared link needs the same options, signing key included)");
    return existing;
  }
  auto link = std::make_shared<Link>(Private{}, endpoint, options);
  slot = link;
  return link;
}

Link::Link(Private, Endpoint endpoint, LinkOptions options)
    : endpoint_(std::move(endpoint)), options_(options), parser_(ParserOptions{false, options.signing}) {
  if (options_.signing) signer_.emplace(*options_.signing);
  if (::pipe2(wake_, O_CLOEXEC | O_NONBLOCK) != 0)
    throw LinkError("MAVLink endpoint '" + endpoint_.text + "': cannot create a pipe: " + errnoText(errno));
  try {
    openTransport();
  } catch (...) {
    ::close(wake_[0]);
    ::close(wake_[1]);
    throw;
  }
  thread_ = std::thread([this] { run(); });
}

Link::~Link() {
  stop_ = true;
  const char byte = 1;
  [[maybe_unused]] const auto written = ::write(wake_[1], &byte, 1);
  if (thread_.joinable()) thread_.join();
  closeTransport();
  if (listen_fd_ >= 0) ::close(listen_fd_);
  ::close(wake_[0]);
  ::close(wake_[1]);
}

void Link::openTransport() {
  const std::string& name = endpoint_.text;
  if (endpoint_.kind == Endpoint::Kind::kSerial) {
    const int fd = ::open(endpoint_.device.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
    if (fd < 0) throw LinkError("MAVLink endpoint '" + name + "': cannot open " + endpoint_.device + ": " + errnoText(errno));
    termios tio{};
    if (::tcgetattr(fd, &tio) != 0) {
      const int err = errno;
      ::close(fd);
      throw LinkError("MAVLink endpoint '" + name + "': " + endpoint_.device + " is not a serial port: " + errnoText(err));
    }
    if (::ioctl(fd, TIOCEXCL) != 0) {
      const int err = errno;
      ::close(fd);
      throw LinkError("MAVLink endpoint '" + name + "': cannot open " + endpoint_.device + " exclusively: " + errnoText(err));
    }
    ::cfmakeraw(&tio);  // 8 data bits, no parity, no echo, no line processing
    tio.c_cflag &= ~static_cast<tcflag_t>(CSTOPB | CRTSCTS | PARENB);
    tio.c_cflag |= CLOCAL | CREAD | CS8;
    tio.c_iflag &= ~static_cast<tcflag_t>(IXON | IXOFF | IXANY);
    tio.c_cc[VMIN] = 0;
    tio.c_cc[VTIME] = 0;
    const speed_t speed = baudConstant(endpoint_.baud);
    if (::cfsetispeed(&tio, speed) != 0 || ::cfsetospeed(&tio, speed) != 0 || ::tcsetattr(fd, TCSANOW, &tio) != 0) {
      const int err = errno;
      ::close(fd);
      throw LinkError("MAVLink endpoint '" + name + "': cannot set " + endpoint_.device + " to " +
                      std::to_string(endpoint_.baud) + " baud 8N1 raw: " + errnoText(err));
    }
    ::tcflush(fd, TCIOFLUSH);
    std::lock_guard<std::mutex> lock(send_mutex_);
    fd_ = fd;
    have_peer_ = true;  // a serial line has its one peer from the start (before, nothing was ever sent)
    return;
  }

  if (endpoint_.kind == Endpoint::Kind::kTcp) {
    openTcp();
    return;
  }
  if (endpoint_.kind == Endpoint::Kind::kTcpIn) {
    openTcpServer();
    return;
  }
  const SocketAddress address = resolve(endpoint_, SOCK_DGRAM);

  const int fd = ::socket(address.family(), SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) throw LinkError("MAVLink endpoint '" + name + "': cannot create a UDP socket: " + errnoText(errno));
  const int receive_buffer = 1 << 20;  // bursts of telemetry; the kernel caps it at net.core.rmem_max
  ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &receive_buffer, sizeof receive_buffer);
  dualStack(fd, address.family());
  SocketAddress local;  // udpout: the family's wildcard address (all zero), port 0
  local.storage.ss_family = static_cast<sa_family_t>(address.family());
  local.length = address.length;
  if (endpoint_.kind == Endpoint::Kind::kUdpIn) {
    local = address;
  } else {
    std::lock_guard<std::mutex> lock(send_mutex_);
    std::memcpy(peer_.data(), &address.storage, address.length);
    peer_length_ = address.length;
    have_peer_ = true;
  }
  if (::bind(fd, local.get(), local.length) != 0) {
    const int err = errno;
    ::close(fd);
    throw LinkError("MAVLink endpoint '" + name + "': cannot bind " +
                    (endpoint_.kind == Endpoint::Kind::kUdpIn ? hostPort(endpoint_.host, endpoint_.port, endpoint_.ipv6)
                                                               : std::string("a local UDP port")) +
                    ": " + errnoText(err));
  }
  sockaddr_storage bound{};
  socklen_t length = sizeof bound;
  if (::getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &length) == 0) local_port_ = portOf(bound);
  std::lock_guard<std::mutex> lock(send_mutex_);
  fd_ = fd;
}

// A TCP client: connect within kTcpConnectTimeoutMs (non-blocking connect, then poll), no Nagle
// delay (small telemetry frames go out at once), non-blocking reads and writes as for serial.
void Link::openTcp() {
  const std::string& name = endpoint_.text;
  const SocketAddress address = resolve(endpoint_, SOCK_STREAM);
  const int fd = ::socket(address.family(), SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0) throw LinkError("MAVLink endpoint '" + name + "': cannot create a TCP socket: " + errnoText(errno));
  const auto fail = [&](const std::string& what, int err) {
    ::close(fd);
    throw LinkError("MAVLink endpoint '" + name + "': " + what + ": " + errnoText(err));
  };
  const std::string peer = hostPort(endpoint_.host, endpoint_.port, endpoint_.ipv6);
  if (::connect(fd, address.get(), address.length) != 0) {
    if (errno != EINPROGRESS) fail("cannot connect to " + peer, errno);
    pollfd out{fd, POLLOUT, 0};
    const int ready = ::poll(&out, 1, kTcpConnectTimeoutMs);
    if (ready == 0) fail("cannot connect to " + peer + " within " + std::to_string(kTcpConnectTimeoutMs) + " ms", ETIMEDOUT);
    int err = 0;
    socklen_t length = sizeof err;
    if (ready < 0) err = errno;
    else if (::getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &length) != 0) err = errno;
    if (err != 0) fail("cannot connect to " + peer, err);
  }
  const int on = 1;
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &on, sizeof on);
  std::lock_guard<std::mutex> lock(send_mutex_);
  fd_ = fd;
  have_peer_ = true;
}

// A TCP server: listens at open (a port in use is a LinkError); clients are accepted on the receive
// thread, one at a time (a new client replaces the one before: a ground station that reconnects
// after a dropped Wi-Fi link must not wait for the old connection to time out).
void Link::openTcpServer() {
  const std::string& name = endpoint_.text;
  const SocketAddress address = resolve(endpoint_, SOCK_STREAM);
  const int fd = ::socket(address.family(), SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0) throw LinkError("MAVLink endpoint '" + name + "': cannot create a TCP socket: " + errnoText(errno));
  const int on = 1;
  ::setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on);  // restart at once after a stop
  dualStack(fd, address.family());
  if (::bind(fd, address.get(), address.length) != 0 || ::listen(fd, 4) != 0) {
    const int err = errno;
    ::close(fd);
    throw LinkError("MAVLink endpoint '" + name + "': cannot listen on " +
                    hostPort(endpoint_.host, endpoint_.port, endpoint_.ipv6) + ": " + errnoText(err));
  }
  sockaddr_storage bound{};
  socklen_t length = sizeof bound;
  if (::getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &length) == 0) local_port_ = portOf(bound);
  listen_fd_ = fd;
}

void Link::acceptClient() {
  sockaddr_storage from{};
  socklen_t length = sizeof from;
  const int client = ::accept4(listen_fd_, reinterpret_cast<sockaddr*>(&from), &length, SOCK_CLOEXEC | SOCK_NONBLOCK);
  if (client < 0) {
    if (errno != EAGAIN && errno != EINTR) noteError(std::string("accept failed: ") + errnoText(errno), true);
    return;
  }
  const int on = 1;
  ::setsockopt(client, IPPROTO_TCP, TCP_NODELAY, &on, sizeof on);
  char host[NI_MAXHOST] = "?";
  ::getnameinfo(reinterpret_cast<const sockaddr*>(&from), length, host, sizeof host, nullptr, 0, NI_NUMERICHOST);
  bool replaced = false;
  {
    std::lock_guard<std::mutex> lock(send_mutex_);
    replaced = fd_ >= 0;
    if (replaced) ::close(fd_);
    fd_ = client;
    have_peer_ = true;
  }
  std::lock_guard<std::mutex> lock(state_mutex_);
  ++stats_.clients_accepted;
  stats_.client = hostPort(host, portOf(from), from.ss_family == AF_INET6);
  if (replaced) stats_.last_error = "MAVLink endpoint '" + endpoint_.text + "': a new client replaced the connected one";
}

void Link::closeTransport() {
  std::lock_guard<std::mutex> lock(send_mutex_);
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  if (endpoint_.kind == Endpoint::Kind::kTcpIn) have_peer_ = false;  // until the next client
}

void Link::noteError(const std::string& what, bool receive) {
  std::lock_guard<std::mutex> lock(state_mutex_);
  if (receive) ++stats_.receive_errors;
  stats_.last_error = "MAVLink endpoint '" + endpoint_.text + "': " + what;
}

void Link::run() {
  std::vector<std::uint8_t> buffer(65536);
  // Serial devices and TCP connections are byte streams, read alike; UDP comes in datagrams.
  const bool server = endpoint_.kind == Endpoint::Kind::kTcpIn;
  const bool stream = endpoint_.kind == Endpoint::Kind::kSerial || endpoint_.kind == Endpoint::Kind::kTcp || server;
  while (!stop_) {
    if (server && fd_ < 0) {  // no client: wait for one
      pollfd fds[2] = {{listen_fd_, POLLIN, 0}, {wake_[0], POLLIN, 0}};
      if (::poll(fds, 2, 200) > 0 && fds[1].revents == 0 && !stop_) acceptClient();
      continue;
    }
    if (fd_ < 0) {  // a serial device or a TCP connection that failed: try again every second
      pollfd wake{wake_[0], POLLIN, 0};
      if (::poll(&wake, 1, 1000) > 0 || stop_) break;
      try {
        openTransport();
        std::lock_guard<std::mutex> lock(state_mutex_);
        ++stats_.reopens;
      } catch (const LinkError& e) {
        std::lock_guard<std::mutex> lock(state_mutex_);
        stats_.last_error = e.what();
      }
      continue;
    }
    // TIMESYNC requests are sent from this thread between reads; the poll wakes for the next one
    // (and every 200 ms, so that enableTimeSync() takes effect soon).
    int timeout_ms = 200;
    if (const double rate = timesync_rate_hz_.load(); rate > 0) {
      const auto now_steady = std::chrono::steady_clock::now();
      if (now_steady >= next_timesync_) {
        sendTimesyncRequest();
        next_timesync_ = now_steady + std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::duration<double>(1.0 / rate));
      }
      timeout_ms = static_cast<int>(std::clamp<long long>(
          std::chrono::duration_cast<std::chrono::milliseconds>(next_timesync_ - now_steady).count() + 1, 1, 200));
    }
    pollfd fds[3] = {{fd_, POLLIN, 0}, {wake_[0], POLLIN, 0}, {listen_fd_, POLLIN, 0}};
    const int ready = ::poll(fds, server ? 3 : 2, timeout_ms);
    if (ready < 0) {
      if (errno != EINTR) noteError(std::string("poll failed: ") + errnoText(errno), true);
      continue;
    }
    if (fds[1].revents != 0 || stop_) break;
    if (ready == 0) continue;
    if (server && fds[2].revents != 0) {
      acceptClient();
      if (fds[0].revents == 0) continue;
    }
    if (stream) {
      const ssize_t n = ::read(fd_, buffer.data(), buffer.size());
      const ReceiveTime time = now();
      if (n > 0) {
        handleBytes(buffer.data(), static_cast<std::size_t>(n), time);
      } else if (n < 0 && (errno == EAGAIN || errno == EINTR)) {
        continue;
      } else {  // 0 bytes although readable (hang-up, connection closed), or an error (EIO: unplugged)
        const bool tcp = endpoint_.kind == Endpoint::Kind::kTcp;
        const std::string what = n == 0 ? std::string(tcp || server ? " closed the connection" : " hung up") : ": " + errnoText(errno);
        noteError((server ? "client " + stats().client : transportName()) + what +
                      (server ? "; waiting for the next client" : tcp ? "; reconnecting every second" : "; reopening every second"),
                  true);
        closeTransport();
      }
      continue;
    }
    sockaddr_storage from{};
    socklen_t length = sizeof from;
    const ssize_t n = ::recvfrom(fd_, buffer.data(), buffer.size(), 0, reinterpret_cast<sockaddr*>(&from), &length);
    const ReceiveTime time = now();
    if (n < 0) {
      if (errno != EAGAIN && errno != EINTR) noteError(std::string("receive failed: ") + errnoText(errno), true);
      continue;
    }
    if (endpoint_.kind == Endpoint::Kind::kUdpIn) {  // replies go to the last sender
      std::lock_guard<std::mutex> lock(send_mutex_);
      peer_length_ = std::min<socklen_t>(length, sizeof(sockaddr_in6));
      std::memcpy(peer_.data(), &from, peer_length_);
      have_peer_ = true;
    }
    handleBytes(buffer.data(), static_cast<std::size_t>(n), time);
  }
}

namespace {
std::int64_t steadyNs(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(t.time_since_epoch()).count();
}
}  // namespace

void Link::enableTimeSync(double rate_hz) {
  double current = timesync_rate_hz_.load();
  while (rate_hz > current && !timesync_rate_hz_.compare_exchange_weak(current, rate_hz)) {
  }
}

TimeSyncStatus Link::timeSync() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  TimeSyncStatus s = timesync_.status(steadyNs(std::chrono::steady_clock::now()));
  s.requests_sent = timesync_counts_.requests_sent;
  s.requests_answered = timesync_counts_.requests_answered;
  s.ignored = timesync_counts_.ignored;
  s.v1_answers = timesync_counts_.v1_answers;
  if (!s.valid && timesync_rate_hz_.load() <= 0) s.reason = "TIMESYNC not enabled on this link";
  else if (!s.valid && !autopilot_) s.reason = "no autopilot heard yet (no HEARTBEAT with an autopilot type)";
  return s;
}

std::optional<std::chrono::steady_clock::time_point> Link::autopilotToSteady(std::int64_t autopilot_ns) const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  const auto local = timesync_.toLocalNs(autopilot_ns, steadyNs(std::chrono::steady_clock::now()));
  if (!local) return std::nullopt;
  return std::chrono::steady_clock::time_point(std::chrono::duration_cast<std::chrono::steady_clock::duration>(std::chrono::nanoseconds(*local)));
}

void Link::sendTimesyncRequest() {
  Timesync request;
  {
    std::lock_guard<std::mutex> lock(state_mutex_);
    if (!autopilot_) return;  // nobody to ask yet
    request.target_system = autopilot_->sysid;
    request.target_component = autopilot_->compid;
    request.ts1 = steadyNs(std::chrono::steady_clock::now());
    timesync_pending_.push_back(request.ts1);
    while (timesync_pending_.size() > 64) timesync_pending_.pop_front();
    ++timesync_counts_.requests_sent;
  }
  send(request);
}

void Link::handleBytes(const std::uint8_t* data, std::size_t n, const ReceiveTime& time) {
  if (signer_) parser_.restoreSigningTimestamp(restored_timestamp_.load());  // a max: cheap, and only ever raises
  std::vector<Received> received = parser_.feed(data, n);
  if (signer_ && !received.empty()) advanceSigningTimestamp(parser_.signingLocalTimestamp());
  std::vector<Timesync> answers;  // sent once the state lock is released
  {
    std::lock_guard<std::mutex> lock(state_mutex_);
    ++stats_.reads;
    stats_.parser = parser_.stats();
    for (const Received& r : received) {
      Entry entry{r.message, r.header, time};
      const std::size_t index = r.message.index();
      latest_[index] = entry;
      int slot = -1;
      std::visit([&slot](const auto& m) { slot = detail::historySlot<std::decay_t<decltype(m)>>(); }, r.message);
      if (slot >= 0) {
        auto& h = history_[static_cast<std::size_t>(slot)];
        h.push_back(std::move(entry));
        while (h.size() > options_.history_length) h.pop_front();
      }
      if (const auto* ts = std::get_if<Timesync>(&r.message)) {
        const std::uint8_t our_sysid = options_.system_id != 0 ? options_.system_id : autopilot_ ? autopilot_->sysid : 1;
        const bool to_us = (ts->target_system == 0 || ts->target_system == our_sysid) &&
                           (ts->target_component == 0 || ts->target_component == options_.component_id);
        if (ts->tc1 == 0) {  // a request: answer with our time at its arrival, ts1 mirrored
          if (to_us) {
            Timesync answer;
            answer.tc1 = steadyNs(time.steady);
            answer.ts1 = ts->ts1;
            answer.target_system = r.header.sysid;
            answer.target_component = r.header.compid;
            answers.push_back(answer);
            ++timesync_counts_.requests_answered;
          }
        } else {  // an answer: ours only if it mirrors one of our requests and comes from the autopilot
          const auto pending = std::find(timesync_pending_.begin(), timesync_pending_.end(), ts->ts1);
          const bool from_autopilot = autopilot_ && autopilot_->sysid == r.header.sysid && autopilot_->compid == r.header.compid;
          if (pending != timesync_pending_.end() && from_autopilot && to_us) {
            if (ts->target_system == 0) ++timesync_counts_.v1_answers;
            timesync_pending_.erase(pending);
            timesync_.addSample(ts->ts1, ts->tc1, steadyNs(time.steady));
          } else {
            ++timesync_counts_.ignored;
          }
        }
      }
      if (const auto* hb = std::get_if<Heartbeat>(&r.message)) {
        if (!autopilot_ && hb->autopilot != kAutopilotInvalid) autopilot_ = AutopilotInfo{r.header.sysid, r.header.compid, *hb, time};
        else if (autopilot_ && autopilot_->sysid == r.header.sysid && autopilot_->compid == r.header.compid) {
          autopilot_->heartbeat = *hb;
          autopilot_->time = time;
        }
      }
    }
  }
  for (const Timesync& answer : answers) send(answer);
  if (received.empty()) return;
  std::lock_guard<std::mutex> lock(listener_mutex_);
  for (const Received& r : received)
    for (const auto& [id, callback] : listeners_) callback(r, time);
}

std::uint8_t Link::systemId() const {
  if (options_.system_id != 0) return options_.system_id;
  std::lock_guard<std::mutex> lock(state_mutex_);
  return autopilot_ ? autopilot_->sysid : 1;
}

std::string Link::transportName() const {
  return endpoint_.kind == Endpoint::Kind::kSerial ? endpoint_.device : hostPort(endpoint_.host, endpoint_.port, endpoint_.ipv6);
}

bool Link::writeAll(const std::uint8_t* data, std::size_t n) {
  // Called with send_mutex_ held.
  const bool tcp = endpoint_.kind == Endpoint::Kind::kTcp;
  if (endpoint_.kind != Endpoint::Kind::kSerial && !tcp) {
    const ssize_t sent = ::sendto(fd_, data, n, MSG_NOSIGNAL, reinterpret_cast<const sockaddr*>(peer_.data()), peer_length_);
    if (sent == static_cast<ssize_t>(n)) return true;
    noteError(std::string("send failed: ") + (sent < 0 ? errnoText(errno) : "short write"), false);
    return false;
  }
  std::size_t done = 0;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(200);
  while (done < n) {
    // send() with MSG_NOSIGNAL on a socket: a peer that has gone gives EPIPE, not a SIGPIPE.
    const ssize_t w = tcp ? ::send(fd_, data + done, n - done, MSG_NOSIGNAL) : ::write(fd_, data + done, n - done);
    if (w > 0) {
      done += static_cast<std::size_t>(w);
      continue;
    }
    if (w < 0 && errno != EAGAIN && errno != EINTR) {
      noteError(transportName() + ": write failed: " + errnoText(errno), false);
      return false;
    }
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) {
      noteError(transportName() + (tcp ? ": write timed out (peer not reading)" : ": write timed out (device not draining)"), false);
      return false;
    }
    pollfd out{fd_, POLLOUT, 0};
    ::poll(&out, 1, static_cast<int>(left.count()));
  }
  return true;
}

bool Link::send(const Message& message) {
  const std::uint8_t sysid = systemId();
  std::lock_guard<std::mutex> lock(send_mutex_);
  auto count = [this](bool ok, std::size_t bytes, bool no_peer) {
    std::lock_guard<std::mutex> state(state_mutex_);
    if (ok) {
      ++stats_.frames_sent;
      stats_.bytes_sent += bytes;
    } else if (no_peer) {
      ++stats_.send_no_peer;
    } else {
      ++stats_.send_errors;
    }
    return ok;
  };
  if (fd_ < 0 && endpoint_.kind == Endpoint::Kind::kTcpIn) return count(false, 0, true);  // no client yet
  if (fd_ < 0) {
    noteError("not sent: the transport is closed (reopening)", false);
    return count(false, 0, false);
  }
  if (!have_peer_) return count(false, 0, true);
  const std::vector<std::uint8_t> frame = signer_ ? signer_->encode(message, seq_++, sysid, options_.component_id)
                                                 : encode(message, seq_++, sysid, options_.component_id);
  return count(writeAll(frame.data(), frame.size()), frame.size(), false);
}

std::uint64_t Link::signingTimestamp() const {
  std::lock_guard<std::mutex> lock(send_mutex_);
  return signer_ ? signer_->lastTimestamp() : 0;
}

void Link::advanceSigningTimestamp(std::uint64_t timestamp) {
  std::lock_guard<std::mutex> lock(send_mutex_);
  if (signer_) signer_->advanceTo(timestamp);
}

void Link::restoreSigningTimestamp(std::uint64_t stored) {
  if (!signer_) return;
  advanceSigningTimestamp(stored);
  std::uint64_t current = restored_timestamp_.load();
  while (stored > current && !restored_timestamp_.compare_exchange_weak(current, stored)) {
  }
}

std::optional<AutopilotInfo> Link::autopilot() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return autopilot_;
}

LinkStats Link::stats() const {
  std::lock_guard<std::mutex> lock(state_mutex_);
  return stats_;
}

int Link::addListener(Listener callback) {
  std::lock_guard<std::mutex> lock(listener_mutex_);
  listeners_.emplace_back(next_listener_, std::move(callback));
  return next_listener_++;
}

void Link::removeListener(int id) {
  std::lock_guard<std::mutex> lock(listener_mutex_);
  for (auto it = listeners_.begin(); it != listeners_.end(); ++it)
    if (it->first == id) {
      listeners_.erase(it);
      return;
    }
}

}  // namespace safeland::mavlink
