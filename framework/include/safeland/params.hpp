#pragma once
/// Parameter schema and validated parameter values of a stage instance.
#include <cstdlib>
#include <functional>
#include <iomanip>
#include <iostream>  // kept: plugins may rely on it through this header
#include <map>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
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

  /// False for an optional parameter (ParamTable::add on a std::optional member): it has no
  /// default and is absent from Params unless the pipeline sets it. Marked by an empty string
  /// default on a bool or numeric type, so that ParamSpec's layout (the plugin ABI) is unchanged.
  bool hasDefault() const {
    return type == ParamType::kString || type == ParamType::kPath || !std::holds_alternative<std::string>(default_value);
  }

  /// An optional numeric parameter's old sentinel spelling (e.g. -1 = "use the scenario's"): the
  /// pipeline validator reads that value as unset (the parameter stays absent from Params) and
  /// logs a deprecation warning naming the file, line, stage and parameter. It is kept, formatted,
  /// in `choices`, which numeric types do not otherwise use, so that ParamSpec's layout (the plugin
  /// ABI) is unchanged; a host without this rule passes the value on and ParamTable reads it as unset.
  /// Inline (no new framework symbol), so that a plugin using it loads into any host of this ABI.
  ParamSpec& deprecatedUnset(double old_spelling) {
    std::ostringstream text;
    text << std::setprecision(17) << old_spelling;  // "-1", "0": read back exactly by strtod
    choices.push_back(text.str());
    return *this;
  }
  /// The old spellings deprecatedUnset() recorded (none for a non-numeric or non-optional parameter).
  std::vector<double> deprecatedUnsetSpellings() const {
    std::vector<double> spellings;
    if (type != ParamType::kInt && type != ParamType::kDouble) return spellings;
    if (hasDefault()) return spellings;
    for (const auto& c : choices) spellings.push_back(std::strtod(c.c_str(), nullptr));
    return spellings;
  }
  /// True when `value` (an integer or a number) is one of deprecatedUnsetSpellings().
  bool isDeprecatedUnset(const ParamValue& value) const {
    double number = 0.0;
    if (const long long* i = std::get_if<long long>(&value)) number = static_cast<double>(*i);
    else if (const double* d = std::get_if<double>(&value)) number = *d;
    else return false;
    for (double spelling : deprecatedUnsetSpellings())
      if (number == spelling) return true;
    return false;
  }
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

  /// Values filled from the schema's defaults only (optional parameters stay absent).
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

/// The deprecation warning for a value that is an old spelling of unset (spec.isDeprecatedUnset):
/// "stage 'S': parameter 'P': -1 is deprecated, read as unset; leave 'P' out instead (DOC)".
std::string deprecatedUnsetMessage(const std::string& stage_name, const ParamSpec& spec, const ParamValue& value);

/// Each parameter declared once: one line binds a parameter's name, type, default, range or
/// choices, unit and doc to a member of the plugin's config struct C. The plugin's schema
/// (describe()) and its filled struct (configure()) both come from the table:
///
///   struct MyConfig { double diameter_m = 5.0; Mode mode = Mode::kFast; std::optional<double> fps_hz; };
///
///   const ParamTable<MyConfig>& myParams() {
///     static const ParamTable<MyConfig> table = [] {
///       ParamTable<MyConfig> t;
///       t.add(&MyConfig::diameter_m, "diameter_m", "m", "zone diameter").range(0.1, 100);
///       t.choice(&MyConfig::mode, "mode", {{"fast", Mode::kFast}, {"exact", Mode::kExact}}, "which search");
///       t.add(&MyConfig::fps_hz, "fps", "Hz", "frame rate; unset = the camera's").range(1, 1000);
///       return t;
///     }();
///     return table;
///   }
///   describe(): StageDescriptor::forKind(..., myParams().specs());
///   configure(p): config_ = myParams().read(p);
///
/// - The type comes from the member's type: bool, any integer (int), any floating point (double),
///   std::string (string; `path()` for a kPath), an enum or other value through `choice()` (a string
///   in YAML), std::optional<T> (an optional parameter: no default, std::nullopt unless set).
/// - The default is the member's value in a default-constructed C, so it is written once, in C.
/// - A member is a pointer to member or, for a nested member, a function C& -> T&.
/// - `include(&C::part, table_of_part)` adds another struct's table for the member `part`.
/// - `optional(member, name, old_sentinel, ...)`: an optional parameter whose old spelling (e.g.
///   -1 = "use the scenario's") is still accepted, as unset: the pipeline validator drops it with a
///   deprecation warning (spdlog) naming the file, line, stage and parameter (ParamSpec::
///   deprecatedUnset). The declared range applies to real values only; the old spelling may lie
///   outside it.
/// read() expects values the pipeline validator has checked against specs(); an unknown name or
/// a wrong type is a plugin bug and throws std::invalid_argument (from Params).
template <class C>
class ParamTable {
  /// The type of the member that `member` (a pointer to member, or a function C& -> T&) names.
  template <class Member>
  using FieldType = std::remove_cv_t<std::remove_reference_t<std::invoke_result_t<Member, C&>>>;

 public:
  template <class Member>
  ParamSpec& add(Member member, std::string name, std::string unit, std::string doc) {
    using T = FieldType<Member>;
    if constexpr (IsOptional<T>::value)
      return bindOptional<Member, typename T::value_type>(member, std::move(name), std::nullopt, std::move(unit), std::move(doc));
    else
      return bind(member, ParamSpec{std::move(name), kindOf<T>(), {}, {}, {}, {}, std::move(unit), std::move(doc)},
                  [](const Params& p, const std::string& n) { return getAs<T>(p, n); },
                  [](const T& v) { return ParamValue(toValue(v)); });
  }

  /// A string member resolved relative to the pipeline file (ParamType::kPath).
  template <class Member>
  ParamSpec& path(Member member, std::string name, std::string doc) {
    static_assert(std::is_same_v<FieldType<Member>, std::string>, "path() binds a std::string member");
    return bind(member, ParamSpec{std::move(name), ParamType::kPath, {}, {}, {}, {}, "", std::move(doc)},
                [](const Params& p, const std::string& n) { return p.getString(n); },
                [](const std::string& v) { return ParamValue(v); });
  }

  /// A member of any type with ==, spelt in YAML as one of the names (an enum, or a bool read as
  /// two words). The default's name is the one whose value equals the default-constructed member.
  template <class Member>
  ParamSpec& choice(Member member, std::string name, std::vector<std::pair<std::string, FieldType<Member>>> options,
                    std::string doc) {
    using T = FieldType<Member>;
    std::vector<std::string> names;
    for (const auto& option : options) names.push_back(option.first);
    ParamSpec spec{name, ParamType::kString, {}, {}, {}, {}, "", std::move(doc)};
    spec.choices = names;
    return bind(
        member, std::move(spec),
        [options](const Params& p, const std::string& n) {
          const std::string& text = p.getString(n);
          for (const auto& option : options)
            if (option.first == text) return option.second;
          throw std::invalid_argument("stage '" + p.stageName() + "': parameter '" + n + "': '" + text + "' is not one of its choices");
        },
        [options, name](const T& v) {
          for (const auto& option : options)
            if (option.second == v) return ParamValue(option.first);
          throw std::logic_error("parameter '" + name + "': the member's value has no name among the choices");
        });
  }

  /// An optional parameter whose old sentinel spelling is read as unset, with a warning.
  template <class Member, class T>
  ParamSpec& optional(Member member, std::string name, T old_sentinel, std::string unit, std::string doc) {
    using Value = typename FieldType<Member>::value_type;
    return bindOptional<Member, Value>(member, std::move(name), static_cast<Value>(old_sentinel), std::move(unit), std::move(doc));
  }

  /// Every parameter of `part`'s table, bound to the member `part` of C (in that table's order).
  template <class Part>
  void include(Part C::*part, const ParamTable<Part>& table) {
    const C defaults{};
    for (std::size_t i = 0; i < table.specs_.size(); ++i) {
      ParamSpec spec = table.specs_[i];
      spec.default_value = table.writers_[i](defaults.*part);  // C's own initialiser of `part` may differ from Part{}
      specs_.push_back(std::move(spec));
      readers_.push_back([part, read = table.readers_[i]](C& c, const Params& p) { read(c.*part, p); });
      writers_.push_back([part, write = table.writers_[i]](const C& c) { return write(c.*part); });
    }
  }

  const std::vector<ParamSpec>& specs() const { return specs_; }

  /// The config struct filled from validated values (members of absent parameters keep C{}'s value).
  C read(const Params& params) const {
    C config{};
    for (const auto& read_one : readers_) read_one(config, params);
    return config;
  }

  /// The values a config struct stands for (an unset optional is left out): read(write(c)) == c.
  Params write(const C& config, std::string stage_name = "test") const {
    std::map<std::string, ParamValue> values;
    for (std::size_t i = 0; i < specs_.size(); ++i) {
      ParamValue v = writers_[i](config);
      if (specs_[i].type == ParamType::kString || specs_[i].type == ParamType::kPath || !std::holds_alternative<std::string>(v))
        values[specs_[i].name] = std::move(v);
    }
    return Params(std::move(stage_name), std::move(values));
  }

 private:
  template <class>
  friend class ParamTable;
  template <class U> struct IsOptional : std::false_type {};
  template <class U> struct IsOptional<std::optional<U>> : std::true_type {};

  template <class T>
  static constexpr ParamType kindOf() {
    static_assert(std::is_arithmetic_v<T> || std::is_same_v<T, std::string>,
                  "ParamTable::add binds bool, integer, floating-point, std::string or std::optional of those; use choice() for an enum");
    if constexpr (std::is_same_v<T, bool>) return ParamType::kBool;
    else if constexpr (std::is_integral_v<T>) return ParamType::kInt;
    else if constexpr (std::is_floating_point_v<T>) return ParamType::kDouble;
    else return ParamType::kString;
  }
  template <class T>
  static T getAs(const Params& p, const std::string& n) {
    if constexpr (std::is_same_v<T, bool>) return p.getBool(n);
    else if constexpr (std::is_integral_v<T>) return static_cast<T>(p.getInt(n));
    else if constexpr (std::is_floating_point_v<T>) return static_cast<T>(p.getDouble(n));
    else return p.getString(n);
  }
  template <class T>
  static auto toValue(const T& v) {
    if constexpr (std::is_same_v<T, bool> || std::is_same_v<T, std::string>) return v;
    else if constexpr (std::is_integral_v<T>) return static_cast<long long>(v);
    else return static_cast<double>(v);
  }

  template <class Member, class Read, class Write>
  ParamSpec& bind(Member member, ParamSpec spec, Read read, Write write) {
    C defaults{};
    spec.default_value = write(std::invoke(member, defaults));
    readers_.push_back([member, read, name = spec.name](C& c, const Params& p) { std::invoke(member, c) = read(p, name); });
    // An accessor function takes C& (one form for reading and writing); writing only reads through it.
    writers_.push_back([member, write](const C& c) { return write(std::invoke(member, const_cast<C&>(c))); });
    specs_.push_back(std::move(spec));
    return specs_.back();
  }

  template <class Member, class T>
  ParamSpec& bindOptional(Member member, std::string name, std::optional<T> old_sentinel, std::string unit, std::string doc) {
    static_assert(!std::is_same_v<T, std::string>, "for an optional text bind a std::string and let empty mean unset");
    ParamSpec spec{std::move(name), kindOf<T>(), {}, {}, {}, {}, std::move(unit), std::move(doc)};
    ParamSpec& bound = bind(
        member, std::move(spec),
        [old_sentinel](const Params& p, const std::string& n) -> std::optional<T> {
          // Absent; or the unset marker itself, from a host that fills every schema default.
          if (!p.has(n) || std::holds_alternative<std::string>(p.values().at(n)))
            return std::nullopt;
          const T value = getAs<T>(p, n);
          // The pipeline validator drops the old spelling (and warns, naming the file and line)
          // before configure(); this covers Params built another way (tests, an older host).
          if (old_sentinel && value == *old_sentinel) return std::nullopt;
          return value;
        },
        // Unset is written as the empty-string marker (ParamSpec::hasDefault()).
        [](const std::optional<T>& v) { return v ? ParamValue(toValue(*v)) : ParamValue(std::string()); });
    if (old_sentinel) bound.deprecatedUnset(static_cast<double>(*old_sentinel));
    return bound;
  }

  std::vector<ParamSpec> specs_;
  std::vector<std::function<void(C&, const Params&)>> readers_;
  std::vector<std::function<ParamValue(const C&)>> writers_;
};

}  // namespace safeland
