#pragma once
// Reading MAVLink telemetry logs (.tlog, as QGroundControl and MAVProxy write them): each record is
// a 64-bit big-endian timestamp (microseconds since the UNIX epoch, the logger's receive time)
// followed by one raw MAVLink 1 or 2 frame. See docs/flying-a-drone.md, "Recorded flights".
#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <tuple>
#include <vector>

#include <safeland/mavlink/codec.hpp>
#include <safeland/mavlink/signing.hpp>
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
  // MAVLink 2 signing (a log of an autopilot that signs, e.g. PX4 1.17+ with a key).
  std::uint64_t signed_frames = 0;       ///< records holding a signed frame
  std::uint64_t signed_verified = 0;     ///< with a key: signature right and timestamp newer than its stream's last
  std::uint64_t bad_signature = 0;       ///< with a key: signed with another key or altered (record skipped)
  std::uint64_t signature_replayed = 0;  ///< with a key: timestamp not newer than its stream's last (record skipped)
  std::uint64_t unsigned_dropped = 0;    ///< with a key and without accept_unsigned: unsigned frames (record skipped)
};

/// How signed frames in a log are treated. Without a key their signatures cannot be checked: they
/// are read (a log is what the ground station received and kept) and counted. With a key, only
/// frames signed with it, each newer than the last of its stream (system id, component id, link id),
/// are read; the one-minute window of a live link does not apply (a log is read long after).
struct SigningCheck {
  std::optional<mavlink::SigningKey> key;
  bool accept_unsigned = false;  ///< with a key: read unsigned (and MAVLink 1) frames too
};

/// The bytes of a .tlog read into records. Damaged records (garbage, a frame cut short, a bad
/// checksum) are skipped and counted, the reader resynchronising at the next plausible record (a
/// start byte after a timestamp within a day of the previous good one). Throws std::runtime_error
/// naming the file when it cannot be read, is empty, or holds no record at all.
/// Throws the same when a key is given and no frame passes it (naming how many had a bad signature).
std::vector<Record> readTlog(const std::string& path, ReadStats& stats, const SigningCheck& signing = {});
/// The same from bytes in memory; `name` is used in messages.
std::vector<Record> parseTlog(const std::vector<std::uint8_t>& bytes, const std::string& name, ReadStats& stats,
                              const SigningCheck& signing = {});

/// The telemetry the live source uses (LOCAL_POSITION_NED, ATTITUDE, DISTANCE_SENSOR, ALTITUDE),
/// timed by the log's timestamps, from the senders whose system id is `sysid` (-1: any); each
/// series sorted by time.
telemetry::TelemetryInput telemetryInput(const std::vector<Record>& records, int sysid);

/// The samples of `in` (each series sorted) with from_s <= t_s <= to_s: what the interpolation at
/// one time needs, without scanning a whole flight per frame.
telemetry::TelemetryInput window(const telemetry::TelemetryInput& in, double from_s, double to_s);

}  // namespace safeland::tlog
