#pragma once
/// Message signing as the stages that open a MAVLink link configure and report it (the live source,
/// the MAVLink sink): their three parameters, declared once, and the counters for their stats
/// files. Header only: the MAVLink library itself depends on neither the framework's parameter
/// table nor nlohmann-json; the stages using this header do.
#include <exception>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>
#include <safeland/params.hpp>

#include "safeland/mavlink/codec.hpp"
#include "safeland/mavlink/signing.hpp"

namespace safeland::mavlink {

struct SigningParams {
  std::string key_file;
  int link_id = 0;
  bool accept_unsigned = false;
};

/// `signing_key_file`, `signing_link_id`, `accept_unsigned`: include() it into a stage's table.
inline const ParamTable<SigningParams>& signingParamTable() {
  using C = SigningParams;
  static const ParamTable<C> table = [] {
    ParamTable<C> t;
    t.path(&C::key_file, "signing_key_file", "MAVLink 2 signing: a file of 64 hex digits, the 32-byte secret key (chmod 600; the same for every stage on this endpoint); empty = no signing");
    t.add(&C::link_id, "signing_link_id", "", "with signing: the link id in our signatures").range(0, 255);
    t.add(&C::accept_unsigned, "accept_unsigned", "", "with signing: also act on unsigned (and MAVLink 1) frames; off = they are dropped and counted");
    return t;
  }();
  return table;
}

/// The link's signing options from the parameters; on a bad key file, false and `error` naming
/// the parameter and the file.
inline bool signingFromParams(const SigningParams& p, std::optional<SigningOptions>& out, std::string& error) {
  try {
    out = signingOptions(p.key_file, p.link_id, p.accept_unsigned);
    return true;
  } catch (const std::exception& e) {
    error = std::string("parameter 'signing_key_file': ") + e.what();
    return false;
  }
}

inline nlohmann::json signingStatsJson(bool signing_on, const ParserStats& s) {
  return {{"on", signing_on},
          {"verified", s.signed_verified},
          {"bad_signature", s.bad_signature},
          {"replayed", s.signature_replayed},
          {"unsigned_rejected", s.unsigned_rejected},
          {"signed_not_verified", s.signed_not_verified}};
}

}  // namespace safeland::mavlink
