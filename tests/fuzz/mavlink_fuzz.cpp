// Fuzz target: the MAVLink stream parser (framework/mavlink) on arbitrary bytes, fed in chunks
// whose sizes come from the input itself. Checks what the parser promises (codec.hpp): the byte
// accounting, bounded buffering, and that every delivered message survives encode -> parse.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "safeland/testing/fuzz_check.hpp"
#include "safeland/mavlink/codec.hpp"

using namespace safeland::mavlink;

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1) return 0;
  ParserOptions options;
  options.accept_unverified_signed = data[0] & 1;
  // Bit 1: signing on (a fixed key; bit 0 then accepts unsigned frames), so the verification
  // path is fuzzed too.
  const bool signing = data[0] & 2;
  if (signing) options.signing = SigningOptions{signingKeyFromPassphrase("fuzz"), 0, (data[0] & 1) != 0};
  // The first byte also picks the chunk size (1..64 bytes) the stream is fed in.
  const std::size_t chunk = 1 + (data[0] >> 2);
  Parser parser(options);
  std::vector<Received> messages;
  const auto keep = [&](const Received& r) { messages.push_back(r); };
  for (std::size_t at = 1; at < size; at += chunk) {
    parser.feed(data + at, std::min(chunk, size - at), keep);
    SAFELAND_FUZZ_CHECK(parser.pending() <= kMaxBufferedBytes, "at most two frames are buffered");
  }
  parser.finish(keep);
  const ParserStats& s = parser.stats();
  SAFELAND_FUZZ_CHECK(s.bytes_received == size - 1, "every byte is counted");
  SAFELAND_FUZZ_CHECK(s.bytes_received == s.bytes_accepted + s.bytes_discarded + parser.pending(), "byte accounting");
  SAFELAND_FUZZ_CHECK(s.messages == messages.size(), "message count");
  for (const Received& r : messages) {
    SAFELAND_FUZZ_CHECK(!signing || (data[0] & 1) || (r.header.incompat_flags & kIncompatSigned),
                        "with signing on, only signed frames are delivered");
    // A delivered message, encoded again, parses back to the same bytes.
    const std::vector<std::uint8_t> frame = encode(r.message, r.header.seq, r.header.sysid, r.header.compid);
    Parser again;
    const std::vector<Received> back = again.feed(frame);
    SAFELAND_FUZZ_CHECK(back.size() == 1, "a re-encoded message parses");
    SAFELAND_FUZZ_CHECK(encode(back[0].message, r.header.seq, r.header.sysid, r.header.compid) == frame,
                        "a re-encoded message round-trips");
  }
  return 0;
}
