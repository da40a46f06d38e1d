#pragma once
/// Reading a scenario's YAML with checks (types, ranges, magnitudes, unknown keys, paths): each
/// reader throws ParseError naming the key path, which parseScenario() and randomScenarioDocument()
/// turn into a Status. Private to the plugin (scenario.cpp, trajectories.cpp, random_scenario.cpp).
#include <initializer_list>
#include <stdexcept>
#include <string>
#include <vector>

#include <opencv2/core/types.hpp>
#include <yaml-cpp/yaml.h>

#include <safeland/types.hpp>

#include "scenario.hpp"

namespace safeland::sim::detail {

/// Parse failure with the key path; converted to Status::invalidInput at the top.
struct ParseError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

[[noreturn]] void fail(const std::string& key, const std::string& what);
/// `node` is a list or null: a plain value or a map would read as an empty list (its size() is 0).
void expectList(const YAML::Node& node, const std::string& key);

double getReal(const YAML::Node& node, const std::string& key);
/// Finite and within +-kMaxScenarioMagnitude.
void checkMagnitude(double v, const std::string& key);
/// map[name] under ctx, or fallback when absent or null.
double real(const YAML::Node& map, const char* name, double fallback, const std::string& ctx);
bool boolean(const YAML::Node& map, const char* name, bool fallback, const std::string& ctx);
std::string text(const YAML::Node& map, const char* name, const std::string& fallback, const std::string& ctx);
/// A list of exactly `count` numbers.
std::vector<double> numbers(const YAML::Node& n, const std::string& key, size_t count);
Vec2 vec2(const YAML::Node& map, const char* name, Vec2 fallback, const std::string& ctx);
Vec3 vec3(const YAML::Node& map, const char* name, Vec3 fallback, const std::string& ctx);
/// Three components in 0..255.
cv::Scalar color(const YAML::Node& map, const char* name, cv::Scalar fallback, const std::string& ctx);
/// Every key of `map` is one of `allowed` (a typo is an error, with the list).
void checkKeys(const YAML::Node& map, const std::string& ctx, std::initializer_list<const char*> allowed);
Material material(const std::string& name, const std::string& key);
/// ${data_dir} and ${ENV_VAR} replaced.
std::string substitute(std::string s, const std::string& data_dir, const std::string& key);
/// Substituted, relative to base_dir, normalised.
std::string resolvePath(const std::string& raw, const std::string& base_dir, const std::string& data_dir,
                        const std::string& key);

}  // namespace safeland::sim::detail
