#include "safeland/params.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include <fmt/format.h>

namespace safeland {

const char* toString(ParamType type) {
  switch (type) {
    case ParamType::kBool: return "bool";
    case ParamType::kInt: return "int";
    case ParamType::kDouble: return "double";
    case ParamType::kString: return "string";
    case ParamType::kPath: return "path";
  }
  return "unknown";
}

namespace {
ParamSpec make(std::string name, ParamType type, ParamValue value, std::string unit, std::string doc) {
  ParamSpec spec;
  spec.name = std::move(name);
  spec.type = type;
  spec.default_value = std::move(value);
  spec.unit = std::move(unit);
  spec.doc = std::move(doc);
  return spec;
}
}  // namespace

ParamSpec ParamSpec::boolean(std::string name, bool value, std::string doc) {
  return make(std::move(name), ParamType::kBool, value, "", std::move(doc));
}
ParamSpec ParamSpec::integer(std::string name, long long value, std::string unit, std::string doc) {
  return make(std::move(name), ParamType::kInt, value, std::move(unit), std::move(doc));
}
ParamSpec ParamSpec::real(std::string name, double value, std::string unit, std::string doc) {
  return make(std::move(name), ParamType::kDouble, value, std::move(unit), std::move(doc));
}
ParamSpec ParamSpec::text(std::string name, std::string value, std::string doc) {
  return make(std::move(name), ParamType::kString, std::move(value), "", std::move(doc));
}
ParamSpec ParamSpec::path(std::string name, std::string value, std::string doc) {
  return make(std::move(name), ParamType::kPath, std::move(value), "", std::move(doc));
}
ParamSpec& ParamSpec::range(double min_value, double max_value) {
  min = min_value;
  max = max_value;
  return *this;
}
ParamSpec& ParamSpec::atLeast(double min_value) {
  min = min_value;
  return *this;
}
ParamSpec& ParamSpec::oneOf(std::vector<std::string> allowed) {
  choices = std::move(allowed);
  return *this;
}

std::string formatParamValue(const ParamValue& value) {
  if (const bool* b = std::get_if<bool>(&value)) return *b ? "true" : "false";
  if (const long long* i = std::get_if<long long>(&value)) return std::to_string(*i);
  if (const double* d = std::get_if<double>(&value)) return fmt::format("{}", *d);
  return std::get<std::string>(value);
}

std::string checkParamValue(const ParamSpec& spec, const ParamValue& value) {
  double numeric = 0.0;
  switch (spec.type) {
    case ParamType::kBool:
      if (!std::holds_alternative<bool>(value)) return "expected a bool (true or false)";
      return {};
    case ParamType::kInt:
      if (!std::holds_alternative<long long>(value)) return "expected an integer";
      numeric = static_cast<double>(std::get<long long>(value));
      break;
    case ParamType::kDouble:
      if (const long long* i = std::get_if<long long>(&value)) numeric = static_cast<double>(*i);
      else if (const double* d = std::get_if<double>(&value)) numeric = *d;
      else return "expected a number";
      if (!std::isfinite(numeric)) return "expected a finite number";
      break;
    case ParamType::kString:
    case ParamType::kPath: {
      if (!std::holds_alternative<std::string>(value)) return "expected a string";
      const std::string& s = std::get<std::string>(value);
      if (!spec.choices.empty() && std::find(spec.choices.begin(), spec.choices.end(), s) == spec.choices.end()) {
        std::string all;
        for (const auto& c : spec.choices) all += (all.empty() ? "" : ", ") + c;
        return fmt::format("'{}' is not one of: {}", s, all);
      }
      return {};
    }
  }
  const std::string unit = spec.unit.empty() ? "" : " " + spec.unit;
  if (spec.min && numeric < *spec.min)
    return fmt::format("{}{} is below the minimum {}{}", formatParamValue(value), unit, *spec.min, unit);
  if (spec.max && numeric > *spec.max)
    return fmt::format("{}{} is above the maximum {}{}", formatParamValue(value), unit, *spec.max, unit);
  return {};
}

std::string deprecatedUnsetMessage(const std::string& stage_name, const ParamSpec& spec, const ParamValue& value) {
  return fmt::format("stage '{}': parameter '{}': {} is deprecated, read as unset; leave '{}' out instead ({})", stage_name,
                     spec.name, formatParamValue(value), spec.name, spec.doc);
}

Params Params::defaults(const std::vector<ParamSpec>& schema, std::string stage_name) {
  std::map<std::string, ParamValue> values;
  for (const auto& spec : schema)
    if (spec.hasDefault()) values[spec.name] = spec.default_value;
  return Params(std::move(stage_name), std::move(values));
}

const ParamValue& Params::get(const std::string& name) const {
  auto it = values_.find(name);
  if (it == values_.end())
    throw std::invalid_argument(fmt::format("stage '{}': no parameter '{}'", stage_name_, name));
  return it->second;
}

bool Params::getBool(const std::string& name) const {
  if (const bool* b = std::get_if<bool>(&get(name))) return *b;
  throw std::invalid_argument(fmt::format("stage '{}': parameter '{}' is not a bool", stage_name_, name));
}

long long Params::getInt(const std::string& name) const {
  if (const long long* i = std::get_if<long long>(&get(name))) return *i;
  throw std::invalid_argument(fmt::format("stage '{}': parameter '{}' is not an integer", stage_name_, name));
}

double Params::getDouble(const std::string& name) const {
  const ParamValue& v = get(name);
  if (const double* d = std::get_if<double>(&v)) return *d;
  if (const long long* i = std::get_if<long long>(&v)) return static_cast<double>(*i);
  throw std::invalid_argument(fmt::format("stage '{}': parameter '{}' is not a number", stage_name_, name));
}

const std::string& Params::getString(const std::string& name) const {
  if (const std::string* s = std::get_if<std::string>(&get(name))) return *s;
  throw std::invalid_argument(fmt::format("stage '{}': parameter '{}' is not a string", stage_name_, name));
}

}  // namespace safeland
