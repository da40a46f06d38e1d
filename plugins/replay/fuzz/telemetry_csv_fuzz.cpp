// Fuzz target: the replay source's telemetry CSV parser (replay_io.cpp), as configure() calls it,
// once without and once with a fixed altitude (the altitude column required, then optional). The
// input is the file itself, so any CSV (e.g. the shared data's) is a seed as it is.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>

#include <safeland/testing/fuzz_check.hpp>
#include "../src/replay_io.hpp"

namespace {

void parse(const std::string& text, bool altitude_fixed) {
  std::istringstream in(text);
  safeland::replay::Telemetry telemetry;
  const safeland::Status status =
      safeland::replay::parseTelemetryCsv(in, "fuzz.csv", safeland::replay::TelemetryColumns{}, altitude_fixed, telemetry);
  SAFELAND_FUZZ_CHECK(status.isOk() || !status.message().empty(), "a refusal says why");
  if (!status.isOk()) return;
  SAFELAND_FUZZ_CHECK(!telemetry.empty(), "an accepted file has rows");
  const auto bounded = [](double v) { return std::isnan(v) || std::fabs(v) <= safeland::replay::kMaxTelemetryMagnitude; };
  const auto check = [&](const safeland::replay::TelemetryRow& row) {
    SAFELAND_FUZZ_CHECK(bounded(row.time_s) && bounded(row.altitude_m) && bounded(row.fx_px) && bounded(row.x_m) &&
                            bounded(row.y_m) && bounded(row.yaw_rad),
                        "accepted values are within the limit");
  };
  for (const auto& entry : telemetry.by_file) check(entry.second);
  for (const auto& row : telemetry.by_order) check(row);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  parse(text, false);
  parse(text, true);
  return 0;
}
