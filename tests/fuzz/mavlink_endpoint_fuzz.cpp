// Fuzz target: the MAVLink endpoint parser alone (safeland::mavlink::parseEndpoint, what the live
// source and the MAVLink sink check their `endpoint` parameter with): no socket is opened, nothing
// resolved. Checks what link.hpp promises: a bad string is a LinkError naming it (nothing else
// escapes), and an accepted one is consistent and parses again, written in its plain form, to the
// same endpoint.
#include <arpa/inet.h>

#include <cstddef>
#include <cstdint>
#include <string>

#include "safeland/mavlink/link.hpp"
#include "safeland/testing/fuzz_check.hpp"

using safeland::mavlink::Endpoint;
using safeland::mavlink::LinkError;
using safeland::mavlink::parseEndpoint;

namespace {

const char* schemeOf(Endpoint::Kind kind) {
  switch (kind) {
    case Endpoint::Kind::kUdpIn: return "udpin";
    case Endpoint::Kind::kUdpOut: return "udpout";
    case Endpoint::Kind::kTcp: return "tcp";
    case Endpoint::Kind::kTcpIn: return "tcpin";
    case Endpoint::Kind::kSerial: return "serial";
  }
  return "?";
}

bool hasControlByte(const std::string& s) {
  for (unsigned char c : s)
    if (c < 0x20 || c == 0x7f) return true;
  return false;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  Endpoint e;
  try {
    e = parseEndpoint(text);
  } catch (const LinkError& error) {
    // what() is a C string: a control byte (a NUL) in it would cut the message short.
    const std::string message = error.what();
    SAFELAND_FUZZ_CHECK(hasControlByte(text) ? message.find("control character") != std::string::npos && !hasControlByte(message)
                                             : message.find("'" + text + "'") != std::string::npos,
                        "the error names the endpoint as given (control bytes written \\xNN)");
    return 0;
  }
  SAFELAND_FUZZ_CHECK(e.text == text, "text is the string as given");
  // A control byte (a NUL above all) would be cut off or misread by the C calls that open the link.
  SAFELAND_FUZZ_CHECK(!hasControlByte(text), "no control byte in an accepted endpoint");
  std::string plain;
  if (e.kind == Endpoint::Kind::kSerial) {
    SAFELAND_FUZZ_CHECK(!e.device.empty() && e.host.empty(), "serial: a device, no host");
    SAFELAND_FUZZ_CHECK(e.baud >= 9600 && e.baud <= 4000000, "serial: a supported baud rate");
    plain = "serial:" + e.device + ":" + std::to_string(e.baud);
  } else {
    SAFELAND_FUZZ_CHECK(!e.host.empty() && e.device.empty(), "network: a host, no device");
    SAFELAND_FUZZ_CHECK(e.port >= 0 && e.port <= 65535, "port within 0..65535");
    SAFELAND_FUZZ_CHECK(e.port > 0 || e.kind == Endpoint::Kind::kUdpIn || e.kind == Endpoint::Kind::kTcpIn,
                        "port 0 only where the system picks one");
    if (e.ipv6) {
      const std::string address = e.host.substr(0, e.host.find('%'));  // without the zone
      in6_addr parsed{};
      SAFELAND_FUZZ_CHECK(inet_pton(AF_INET6, address.c_str(), &parsed) == 1, "ipv6: the host is an IPv6 literal");
    } else {
      SAFELAND_FUZZ_CHECK(e.host.find_first_of(":[]") == std::string::npos, "a plain host has no ':', '[' or ']'");
    }
    plain = std::string(schemeOf(e.kind)) + ":" + (e.ipv6 ? "[" + e.host + "]" : e.host) + ":" + std::to_string(e.port);
  }
  Endpoint again;
  try {
    again = parseEndpoint(plain);
  } catch (const LinkError&) {
    SAFELAND_FUZZ_CHECK(false, "an accepted endpoint, written plainly, is accepted again");
  }
  SAFELAND_FUZZ_CHECK(again.kind == e.kind && again.host == e.host && again.ipv6 == e.ipv6 && again.port == e.port &&
                          again.device == e.device && again.baud == e.baud,
                      "and parses to the same endpoint");
  return 0;
}
