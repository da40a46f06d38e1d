#pragma once
// safeland::study: what the evaluation tools share to run a study in pieces (docs/mission-evaluation.md,
// "Studies in pieces"): unit lists ("1-50,77"), shards (--shard K/N: every N-th unit from the K-th),
// the settings file beside an output (<csv>.settings.json: which study, which shard), the rule that an
// existing output is only ever continued (--resume, same study and shard) and never overwritten, and
// a journal of finished units (<csv>.units.jsonl, one JSON line per unit, written and flushed as soon
// as the unit is done) from which a tool renders its CSV and tables, and which `safeland eval merge`
// combines across shards. Header-only: eval-mission, eval-zones, eval-tracker use it.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

namespace safeland::study {

namespace detail {
inline bool parseInteger(const std::string& text, long long& out) {
  try {
    std::size_t used = 0;
    out = std::stoll(text, &used);
    return used == text.size();
  } catch (const std::exception&) {
    return false;
  }
}
}  // namespace detail

/// "1-50,77,80-82" -> {1..50, 77, 80, 81, 82}, ascending, no duplicates. `what` names the list in
/// errors ("seed list", "--cases"). Throws std::invalid_argument.
inline std::vector<int> parseUnitList(const std::string& text, const std::string& what = "seed list") {
  std::vector<int> units;
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    const std::size_t dash = item.find('-', 1);  // a leading '-' is a sign
    long long first = 0, last = 0;
    const bool ok = dash == std::string::npos
                        ? detail::parseInteger(item, first) && detail::parseInteger(item, last)
                        : detail::parseInteger(item.substr(0, dash), first) && detail::parseInteger(item.substr(dash + 1), last);
    if (!ok || last < first || first < std::numeric_limits<int>::min() || last > std::numeric_limits<int>::max())
      throw std::invalid_argument(fmt::format("{} '{}': '{}' is not a number or a range first-last", what, text, item));
    if (last - first >= 10'000'000)
      throw std::invalid_argument(fmt::format("{} '{}': range '{}' has more than 10 million entries", what, text, item));
    for (long long s = first; s <= last; ++s) units.push_back(static_cast<int>(s));
  }
  if (units.empty()) throw std::invalid_argument(fmt::format("{} '{}' is empty", what, text));
  std::sort(units.begin(), units.end());
  if (std::adjacent_find(units.begin(), units.end()) != units.end())
    throw std::invalid_argument(fmt::format("{} '{}' names an entry twice", what, text));
  return units;
}

/// The inverse of parseUnitList: "1-50,77,80-82".
inline std::string unitListText(const std::vector<int>& units) {
  std::string out;
  for (std::size_t i = 0; i < units.size();) {
    std::size_t j = i;
    while (j + 1 < units.size() && units[j + 1] == units[j] + 1) ++j;
    out += (out.empty() ? "" : ",") + (j == i ? std::to_string(units[i]) : fmt::format("{}-{}", units[i], units[j]));
    i = j + 1;
  }
  return out;
}

/// "2/5" -> {2, 5}; throws std::invalid_argument unless 1 <= K <= N.
inline std::pair<int, int> parseShard(const std::string& text) {
  const auto slash = text.find('/');
  long long k = 0, n = 0;
  if (slash == std::string::npos || !detail::parseInteger(text.substr(0, slash), k) || !detail::parseInteger(text.substr(slash + 1), n) ||
      n < 1 || k < 1 || k > n || n > 1'000'000)
    throw std::invalid_argument(fmt::format("--shard '{}': expected K/N with 1 <= K <= N", text));
  return {static_cast<int>(k), static_cast<int>(n)};
}

/// Shard K of N of a study's units (in the study's order): every N-th unit, starting at the K-th.
template <typename T>
std::vector<T> shardOf(const std::vector<T>& units, int shard_index, int shard_count) {
  std::vector<T> out;
  for (std::size_t i = static_cast<std::size_t>(shard_index - 1); i < units.size(); i += static_cast<std::size_t>(shard_count))
    out.push_back(units[i]);
  return out;
}

/// JSON has no NaN or infinity: null stands for a number that is not finite (a mean over nothing),
/// and reads back as NaN. Finite doubles round-trip exactly.
inline nlohmann::json finiteOrNull(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(); }
inline double numberOrNaN(const nlohmann::json& j) { return j.is_null() ? std::numeric_limits<double>::quiet_NaN() : j.get<double>(); }

inline std::string settingsPathFor(const std::string& csv_path) { return csv_path + ".settings.json"; }
inline std::string journalPathFor(const std::string& csv_path) { return csv_path + ".units.jsonl"; }

/// Empty when both settings describe the same study (the "shard" key apart), else a sentence naming
/// the first setting that differs.
inline std::string differingSetting(const nlohmann::json& a, const nlohmann::json& b) {
  std::set<std::string> keys;
  for (auto it = a.begin(); it != a.end(); ++it) keys.insert(it.key());
  for (auto it = b.begin(); it != b.end(); ++it) keys.insert(it.key());
  for (const auto& key : keys) {
    if (key == "shard") continue;
    const nlohmann::json va = a.contains(key) ? a.at(key) : nlohmann::json(), vb = b.contains(key) ? b.at(key) : nlohmann::json();
    if (va != vb) return fmt::format("'{}' is {} in one and {} in the other", key, va.dump(), vb.dump());
  }
  return {};
}

/// The settings file of an output; throws std::runtime_error naming the file when it is missing or bad.
inline nlohmann::json readSettings(const std::string& csv_path) {
  const std::string path = settingsPathFor(csv_path);
  std::ifstream in(path);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot be read (it is written beside {} and says which study it holds)", path, csv_path));
  try {
    nlohmann::json j = nlohmann::json::parse(in);
    if (!j.is_object() || !j.contains("shard") || !j.at("shard").is_string()) throw std::runtime_error("no \"shard\": \"K/N\"");
    parseShard(j.at("shard").get<std::string>());
    return j;
  } catch (const std::exception& e) {
    throw std::runtime_error(fmt::format("{}: {}", path, e.what()));
  }
}

/// Whether to continue the output at `csv_path` for the study `settings` (which holds "shard"):
/// false when there is none yet; true when it exists, `resume` is set and its settings file describes
/// the same study and shard. Throws std::runtime_error (a message for the user) otherwise: an existing
/// output is never overwritten.
inline bool mayContinue(const std::string& csv_path, const nlohmann::json& settings, bool resume) {
  if (!std::filesystem::exists(csv_path)) return false;
  if (!resume) throw std::runtime_error(fmt::format("{} exists: pass --resume to continue that study, or remove it", csv_path));
  const nlohmann::json before = readSettings(csv_path);
  std::string why = differingSetting(settings, before);
  if (why.empty() && before.at("shard") != settings.at("shard"))
    why = fmt::format("it is shard {}, this run is shard {}", before.at("shard").get<std::string>(), settings.at("shard").get<std::string>());
  if (!why.empty()) throw std::runtime_error(fmt::format("{} holds another study ({}); resume it with the same settings", csv_path, why));
  return true;
}

/// Write a whole file through a temporary and a rename, so that a reader (or a crash) never sees half of it.
inline void writeWhole(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out << text;
    out.flush();
    if (!out) throw std::runtime_error(fmt::format("{}: cannot be written", tmp));
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw std::runtime_error(fmt::format("{}: cannot be written ({})", path, ec.message()));
}

/// Finished units of one output, in the order they finished: unit name -> the tool's record.
using Records = std::map<std::string, nlohmann::json>;

/// Read a journal; a last line cut short (a run killed while writing it) is dropped with a warning,
/// any other bad line is an error naming the file and line.
inline Records readJournal(const std::string& path) {
  Records records;
  std::ifstream in(path);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot be read", path));
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  for (std::size_t i = 0; i < lines.size(); ++i) {
    if (lines[i].empty()) continue;
    nlohmann::json j = nlohmann::json::parse(lines[i], nullptr, false);
    if (j.is_discarded() || !j.is_object() || !j.contains("unit") || !j.at("unit").is_string() || !j.contains("record")) {
      if (i + 1 == lines.size()) {
        std::cerr << fmt::format("warning: {}:{}: an unfinished last line (an interrupted run?) is dropped\n", path, i + 1);
        break;
      }
      throw std::runtime_error(fmt::format("{}:{}: not a unit line {{\"unit\": ..., \"record\": ...}}", path, i + 1));
    }
    const std::string unit = j.at("unit").get<std::string>();
    if (!records.emplace(unit, j.at("record")).second) throw std::runtime_error(fmt::format("{}:{}: unit '{}' is there twice", path, i + 1, unit));
  }
  return records;
}

/// The journal of one output (<csv>.units.jsonl) and its settings file: opened for a study, it
/// refuses an existing output unless resumed with the same settings, and keeps what was done.
class Journal {
 public:
  /// `settings` describes the study and holds "shard": "K/N". Throws std::runtime_error with a
  /// message for the user (see mayContinue).
  Journal(const std::string& csv_path, const nlohmann::json& settings, bool resume) : csv_path_(csv_path) {
    const bool resuming = mayContinue(csv_path, settings, resume);
    const std::string journal = journalPathFor(csv_path);
    if (resuming && std::filesystem::exists(journal)) done_ = readJournal(journal);
    // Rewritten whole: a line cut short by a killed run is gone before new lines are appended.
    std::string text;
    for (const auto& [unit, record] : done_) text += line(unit, record);
    writeWhole(settingsPathFor(csv_path), settings.dump(2) + "\n");
    writeWhole(journal, text);
    // The output itself exists from now on, so that a second run without --resume is refused.
    if (!std::filesystem::exists(csv_path)) writeWhole(csv_path, "");
    out_.open(journal, std::ios::app | std::ios::binary);
    if (!out_) throw std::runtime_error(fmt::format("{}: cannot be written", journal));
  }

  const Records& done() const { return done_; }
  bool has(const std::string& unit) const { return done_.count(unit) > 0; }

  /// Record a finished unit: one line, flushed at once (a killed run keeps every whole line).
  void append(const std::string& unit, const nlohmann::json& record) {
    out_ << line(unit, record) << std::flush;
    if (!out_) throw std::runtime_error(fmt::format("{}: cannot be written", journalPathFor(csv_path_)));
    done_.emplace(unit, record);
  }

 private:
  static std::string line(const std::string& unit, const nlohmann::json& record) {
    return nlohmann::json{{"unit", unit}, {"record", record}}.dump() + "\n";
  }
  std::string csv_path_;
  Records done_;
  std::ofstream out_;
};

/// The files of a finished output, byte for byte the same whether one run or a merge of shards
/// wrote them: the settings, the journal in the study's unit order, and the tool's CSV text.
inline void writeFinished(const std::string& csv_path, const nlohmann::json& settings, const Records& records,
                          const std::vector<std::string>& unit_order, const std::string& csv_text) {
  std::string journal;
  for (const auto& unit : unit_order)
    if (auto it = records.find(unit); it != records.end())
      journal += nlohmann::json{{"unit", unit}, {"record", it->second}}.dump() + "\n";
  writeWhole(settingsPathFor(csv_path), settings.dump(2) + "\n");
  writeWhole(journalPathFor(csv_path), journal);
  writeWhole(csv_path, csv_text);
}

/// Shards of one study, combined: the settings (shard 1/1) and every unit's record. Refuses shards
/// of different studies (naming the setting), a shard or a unit given twice, a unit outside its
/// shard (`shardUnits` gives a shard's unit names from its settings); warns about missing shards.
struct Merged {
  nlohmann::json settings;
  Records records;
  std::size_t missing_units = 0;  ///< units of the study in no shard (an interrupted shard)
};

template <typename ShardUnits>
Merged mergeShards(const std::vector<std::string>& csv_paths, ShardUnits shardUnits) {
  Merged merged;
  std::set<int> shards_seen;
  std::map<std::string, std::string> unit_file;
  int shard_count = 0;
  for (const auto& path : csv_paths) {
    const nlohmann::json settings = readSettings(path);
    const auto [k, n] = parseShard(settings.at("shard").get<std::string>());
    if (merged.settings.is_null()) {
      merged.settings = settings;
      shard_count = n;
    } else if (std::string why = differingSetting(merged.settings, settings); !why.empty()) {
      throw std::runtime_error(fmt::format("{} is a shard of another study than {}: {}", path, csv_paths.front(), why));
    } else if (n != shard_count) {
      throw std::runtime_error(fmt::format("{} is shard {}/{}, the others are of {}", path, k, n, shard_count));
    }
    if (!shards_seen.insert(k).second) throw std::runtime_error(fmt::format("{}: shard {}/{} is given twice", path, k, n));
    const std::vector<std::string> expected_list = shardUnits(settings);
    const std::set<std::string> expected(expected_list.begin(), expected_list.end());
    for (auto& [unit, record] : readJournal(journalPathFor(path))) {
      if (!expected.count(unit)) throw std::runtime_error(fmt::format("{}: unit '{}' does not belong to shard {}/{}", path, unit, k, n));
      auto [it, fresh] = unit_file.emplace(unit, path);
      if (!fresh) throw std::runtime_error(fmt::format("{}: unit '{}' is also in {}", path, unit, it->second));
      merged.records.emplace(unit, record);
    }
  }
  for (int k = 1; k <= shard_count; ++k)
    if (!shards_seen.count(k)) std::cerr << fmt::format("warning: shard {}/{} is missing: the tables count the units given\n", k, shard_count);
  merged.settings["shard"] = "1/1";
  for (const auto& unit : shardUnits(merged.settings)) merged.missing_units += !merged.records.count(unit);
  if (merged.missing_units > 0)
    std::cerr << fmt::format("warning: {} of the study's units are in no shard (an interrupted shard?)\n", merged.missing_units);
  return merged;
}

}  // namespace safeland::study
