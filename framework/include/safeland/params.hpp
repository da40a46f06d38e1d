#pragma once
/// Parameter schema and validated parameter values of a stage instance.
#include <map>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace safeland {

enum class ParamType { kBool, kInt, kDouble, kString, kPath };
const char* toString(ParamType type);

using ParamValue = std::variant<bool, long long, double, std::string>;

/// One parameter of a plugin: name, type, default, allowed range or choices, unit, one-line doc.
/// kPath values are resolved relative to the pipeline file that sets them.
struct ParamSpec {
  std::string name;
  ParamType type = ParamType::kDouble;
  ParamValue default_value;
  std::optional<double> min;  ///< inclusive, numeric types only
  std::optional<double> max;  ///< inclusive, numeric types only
  std::vector<std::string> choices;  ///< allowed values, string types only (empty = any)
  std::string unit;
  std::string doc;

  static ParamSpec boolean(std::string name, bool default_value, std::string doc);
  static ParamSpec integer(std::string name, long long default_value, std::string unit, std::string doc);
  static ParamSpec real(std::string name, double default_value, std::string unit, std::string doc);
  static ParamSpec text(std::string name, std::string default_value, std::string doc);
  static ParamSpec path(std::string name, std::string default_value, std::string doc);
  ParamSpec& range(double min_value, double max_value);
  ParamSpec& atLeast(double min_value);
  ParamSpec& oneOf(std::vector<std::string> allowed);
};

/// Human-readable form of a value ("true", "42", "0.5", "grass").
std::string formatParamValue(const ParamValue& value);

/// Validated parameter values of one stage instance: every parameter of the schema is present
/// (defaults filled in), with the right type and in range. Getters throw std::invalid_argument
/// naming the parameter when asked for an unknown name or the wrong type: a plugin bug.
class Params {
 public:
  Params() = default;
  Params(std::string stage_name, std::map<std::string, ParamValue> values)
      : stage_name_(std::move(stage_name)), values_(std::move(values)) {}

  /// Values filled from the schema's defaults only.
  static Params defaults(const std::vector<ParamSpec>& schema, std::string stage_name = "test");

  bool has(const std::string& name) const { return values_.count(name) != 0; }
  bool getBool(const std::string& name) const;
  long long getInt(const std::string& name) const;
  double getDouble(const std::string& name) const;  ///< also accepts an integer value
  const std::string& getString(const std::string& name) const;

  void set(const std::string& name, ParamValue value) { values_[name] = std::move(value); }
  const std::map<std::string, ParamValue>& values() const { return values_; }
  const std::string& stageName() const { return stage_name_; }

 private:
  const ParamValue& get(const std::string& name) const;
  std::string stage_name_;
  std::map<std::string, ParamValue> values_;
};

/// Check one value against its spec; returns an empty string when valid, else the reason.
std::string checkParamValue(const ParamSpec& spec, const ParamValue& value);

}  // namespace safeland
