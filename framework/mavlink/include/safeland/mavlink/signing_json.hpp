#pragma once
/// The signing counters of a link as the stages write them in their stats files (JSON). Header
/// only: the MAVLink library itself does not depend on nlohmann-json; its users do.
#include <nlohmann/json.hpp>

#include "safeland/mavlink/codec.hpp"

namespace safeland::mavlink {

inline nlohmann::json signingStatsJson(bool signing_on, const ParserStats& s) {
  return {{"on", signing_on},
          {"verified", s.signed_verified},
          {"bad_signature", s.bad_signature},
          {"replayed", s.signature_replayed},
          {"unsigned_rejected", s.unsigned_rejected},
          {"signed_not_verified", s.signed_not_verified}};
}

}  // namespace safeland::mavlink
