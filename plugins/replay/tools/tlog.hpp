#pragma once
// Reading MAVLink telemetry logs (.tlog, as QGroundControl and MAVProxy write them): each record is
// a 64-bit big-endian timestamp (microseconds since the UNIX epoch, the logger's receive time)
// followed by one raw MAVLink 1 or 2 frame. See docs/flying-a-drone.md, "Recorded flights".
#include <cstdint>
#include <string>
#include <vector>

#include <safeland/mavlink/codec.hpp>
#include <safeland/telemetry/at_time.hpp>

namespace safeland::tlog {

/// One decoded message with the log's timestamp of its record.
struct Record {
  double t_s = 0.0;  ///< UNIX seconds (the record's timestamp)
  mavlink::Received received;
};

struct ReadStats {
  std::uint64_t records = 0;         ///< records whose frame had a valid start byte and length
  std::uint64_t messages = 0;        ///< of those, decoded (known id, good checksum)
  std::uint64_t unknown_msgid = 0;   ///< ids this codec does not know (skipped whole)
  std::uint64_t bad_frames = 0;      ///< bad checksum or rejected flags: the record is skipped
  std::uint64_t resyncs = 0;         ///< places where no record could start: bytes skipped up to the next one
  std::uint64_t bytes_skipped = 0;
  std::uint64_t first_bad_offset = 0;  ///< byte offset of the first resync (when resyncs > 0)
  double first_t_s = 0.0, last_t_s = 0.0;  ///< first and last record timestamps (UNIX s)
};

/// The bytes of a .tlog read into records. Damaged records (garbage, a frame cut short, a bad
/// checksum) are skipped and counted, the reader resynchronising at the next plausible record (a
/// start byte after a timestamp within a day of the previous good one). Throws std::runtime_error
/// naming the file when it cannot be read, is empty, or holds no record at all.
std::vector<Record> readTlog(const std::string& path, ReadStats& stats);
/// The same from bytes in memory; `name` is used in messages.
std::vector<Record> parseTlog(const std::vector<std::uint8_t>& bytes, const std::string& name, ReadStats& stats);

/// The telemetry the live source uses (LOCAL_POSITION_NED, ATTITUDE, DISTANCE_SENSOR, ALTITUDE),
/// timed by the log's timestamps, from the senders whose system id is `sysid` (-1: any); each
/// series sorted by time.
telemetry::TelemetryInput telemetryInput(const std::vector<Record>& records, int sysid);

/// The samples of `in` (each series sorted) with from_s <= t_s <= to_s: what the interpolation at
/// one time needs, without scanning a whole flight per frame.
telemetry::TelemetryInput window(const telemetry::TelemetryInput& in, double from_s, double to_s);

}  // namespace safeland::tlog
