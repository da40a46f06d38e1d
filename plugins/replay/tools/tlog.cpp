// .tlog reading: records of a big-endian microsecond timestamp and one MAVLink frame (tlog.hpp).
#include "tlog.hpp"

#include <algorithm>
#include <fstream>
#include <iterator>
#include <stdexcept>

namespace safeland::tlog {

namespace {

constexpr std::size_t kStampLength = 8;
constexpr double kPlausibleJumpS = 86400.0;  // a record more than a day from the previous one is garbage

std::uint64_t bigEndian64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v = (v << 8) | p[i];
  return v;
}

/// Length of the MAVLink frame starting at `p` (n bytes available), 0 when none starts there.
std::size_t frameLength(const std::uint8_t* p, std::size_t n) {
  if (n < 2) return 0;
  if (p[0] == mavlink::kMagicV2) {
    if (n < 3) return 0;
    return mavlink::kHeaderLengthV2 + p[1] + mavlink::kChecksumLength +
           ((p[2] & mavlink::kIncompatSigned) ? mavlink::kSignatureLength : 0);
  }
  if (p[0] == mavlink::kMagicV1) return mavlink::kHeaderLengthV1 + p[1] + mavlink::kChecksumLength;
  return 0;
}

// Whether a whole, checksum-valid frame of `length` bytes may be read under `signing`; counts why not.
bool signatureAllows(const std::uint8_t* frame, std::size_t length, const SigningCheck& signing,
                     std::map<std::tuple<std::uint8_t, std::uint8_t, std::uint8_t>, std::uint64_t>& last, ReadStats& stats) {
  const bool is_signed = frame[0] == mavlink::kMagicV2 && (frame[2] & mavlink::kIncompatSigned);
  stats.signed_frames += is_signed;
  if (!signing.key) return true;
  if (!is_signed) {
    if (signing.accept_unsigned) return true;
    ++stats.unsigned_dropped;
    return false;
  }
  const auto verified = mavlink::verifySignedFrame(*signing.key, frame, length);
  if (!verified) {
    ++stats.bad_signature;
    return false;
  }
  // A log is played back long after it was recorded: only the order rule applies, not the parser's
  // one-minute window for a new stream.
  auto& stream_last = last[std::make_tuple(frame[5], frame[6], verified->link_id)];  // v2 header: sysid 5, compid 6
  if (verified->timestamp <= stream_last) {
    ++stats.signature_replayed;
    return false;
  }
  stream_last = verified->timestamp;
  ++stats.signed_verified;
  return true;
}

}  // namespace

std::vector<Record> parseTlog(const std::vector<std::uint8_t>& bytes, const std::string& name, ReadStats& stats,
                              const SigningCheck& signing) {
  stats = ReadStats{};
  if (bytes.empty()) throw std::runtime_error(name + ": empty file (a .tlog holds timestamped MAVLink frames)");
  std::vector<Record> out;
  // Signatures are checked here, per record (signatureAllows): the parser reads signed frames as frames.
  mavlink::ParserOptions parser_options;
  parser_options.accept_unverified_signed = true;
  mavlink::Parser parser(parser_options);
  std::map<std::tuple<std::uint8_t, std::uint8_t, std::uint8_t>, std::uint64_t> last_signed;
  std::size_t p = 0;
  bool have_time = false;
  double last_good_s = 0.0;
  bool skipping = false;
  const std::size_t n = bytes.size();
  // Not a record here: count the start of a damaged stretch once, and rescan from the next byte.
  auto skipByte = [&]() {
    if (!skipping) {
      if (stats.resyncs == 0) stats.first_bad_offset = p;
      ++stats.resyncs;
      skipping = true;
    }
    ++stats.bytes_skipped;
    ++p;
  };
  while (p + kStampLength < n) {
    const double t_s = static_cast<double>(bigEndian64(&bytes[p])) * 1e-6;
    const std::size_t length = frameLength(&bytes[p + kStampLength], n - p - kStampLength);
    const bool plausible = t_s > 0.0 && (!have_time || (t_s > last_good_s - kPlausibleJumpS && t_s < last_good_s + kPlausibleJumpS));
    if (length == 0 || !plausible || p + kStampLength + length > n) {
      skipByte();
      continue;
    }
    const std::uint8_t* frame = &bytes[p + kStampLength];
    const mavlink::ParserStats before = parser.stats();
    std::vector<mavlink::Received> got = parser.feed(frame, length);
    for (auto& r : parser.finish()) got.push_back(std::move(r));
    const mavlink::ParserStats& after = parser.stats();
    if (got.empty() && after.unknown_msgid == before.unknown_msgid) {
      // Not a frame after all (bad checksum, a length byte hit by garbage): rescan from the next byte.
      ++stats.bad_frames;
      skipByte();
      continue;
    }
    skipping = false;
    p += kStampLength + length;
    if (!signatureAllows(frame, length, signing, last_signed, stats)) continue;  // a real frame, not one to read
    ++stats.records;
    if (!have_time) stats.first_t_s = t_s;
    stats.last_t_s = t_s;
    have_time = true;
    last_good_s = t_s;
    stats.unknown_msgid += after.unknown_msgid - before.unknown_msgid;
    for (auto& r : got) {
      ++stats.messages;
      out.push_back({t_s, std::move(r)});
    }
  }
  if (p < n) stats.bytes_skipped += n - p;  // a record cut off by the end of the file
  const std::uint64_t refused = stats.bad_signature + stats.signature_replayed + stats.unsigned_dropped;
  if (stats.records == 0 && refused > 0)
    throw std::runtime_error(name + ": no record passes the signing key: " + std::to_string(stats.bad_signature) +
                             " signed with another key or altered, " + std::to_string(stats.signature_replayed) + " replayed, " +
                             std::to_string(stats.unsigned_dropped) + " unsigned (accept them with --accept-unsigned)");
  if (stats.records == 0)
    throw std::runtime_error(name + ": no MAVLink record found in " + std::to_string(n) +
                             " bytes (expected 8-byte big-endian microsecond timestamps, each followed by a MAVLink frame)");
  return out;
}

std::vector<Record> readTlog(const std::string& path, ReadStats& stats, const SigningCheck& signing) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open");
  std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw std::runtime_error(path + ": read error");
  return parseTlog(bytes, path, stats, signing);
}

telemetry::TelemetryInput window(const telemetry::TelemetryInput& in, double from_s, double to_s) {
  telemetry::TelemetryInput out;
  auto slice = [&](const auto& series, auto& into) {
    using T = typename std::decay_t<decltype(series)>::value_type;
    const auto first = std::lower_bound(series.begin(), series.end(), from_s, [](const T& s, double t) { return s.t_s < t; });
    const auto last = std::upper_bound(first, series.end(), to_s, [](double t, const T& s) { return t < s.t_s; });
    into.assign(first, last);
  };
  slice(in.position, out.position);
  slice(in.attitude, out.attitude);
  slice(in.distance, out.distance);
  slice(in.altitude, out.altitude);
  return out;
}

telemetry::TelemetryInput telemetryInput(const std::vector<Record>& records, int sysid) {
  telemetry::TelemetryInput in;
  for (const Record& r : records) {
    if (sysid >= 0 && r.received.header.sysid != sysid) continue;
    const auto& m = r.received.message;
    if (const auto* p = std::get_if<mavlink::LocalPositionNed>(&m)) in.position.push_back({r.t_s, *p});
    else if (const auto* a = std::get_if<mavlink::Attitude>(&m)) in.attitude.push_back({r.t_s, *a});
    else if (const auto* d = std::get_if<mavlink::DistanceSensor>(&m)) in.distance.push_back({r.t_s, *d});
    else if (const auto* h = std::get_if<mavlink::Altitude>(&m)) in.altitude.push_back({r.t_s, *h});
  }
  // Oldest first, as the interpolation expects; a logger may write a late record out of order.
  auto byTime = [](const auto& a, const auto& b) { return a.t_s < b.t_s; };
  std::stable_sort(in.position.begin(), in.position.end(), byTime);
  std::stable_sort(in.attitude.begin(), in.attitude.end(), byTime);
  std::stable_sort(in.distance.begin(), in.distance.end(), byTime);
  std::stable_sort(in.altitude.begin(), in.altitude.end(), byTime);
  return in;
}

}  // namespace safeland::tlog
