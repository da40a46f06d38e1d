#include "scenario_yaml.hpp"

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>

namespace safeland::sim::detail {

[[noreturn]] void fail(const std::string& key, const std::string& what) { throw ParseError(key + ": " + what); }

void expectList(const YAML::Node& node, const std::string& key) {
  if (!node.IsSequence() && !node.IsNull()) fail(key, "expected a list");
}

double getReal(const YAML::Node& node, const std::string& key) {
  try {
    return node.as<double>();
  } catch (const YAML::Exception&) {
    fail(key, "expected a number");
  }
}

// Every number of a scenario (metres, seconds, degrees, km/h, pixels) is finite and within
// +-kMaxScenarioMagnitude: larger coordinates make the ground mosaic's work unbounded (road markings
// every 6 m along a road to 1e12 m never finish) and overflow the renderer's pixel arithmetic.
void checkMagnitude(double v, const std::string& key) {
  if (!std::isfinite(v)) fail(key, "must be finite");
  if (std::fabs(v) > kMaxScenarioMagnitude)
    fail(key, "must be within +-" + std::to_string(static_cast<long long>(kMaxScenarioMagnitude)) + " (the limit on scenario numbers)");
}

double real(const YAML::Node& map, const char* name, double fallback, const std::string& ctx) {
  const YAML::Node n = map[name];
  if (!n || n.IsNull()) return fallback;
  const double v = getReal(n, ctx + name);
  checkMagnitude(v, ctx + name);
  return v;
}

bool boolean(const YAML::Node& map, const char* name, bool fallback, const std::string& ctx) {
  const YAML::Node n = map[name];
  if (!n || n.IsNull()) return fallback;
  try {
    return n.as<bool>();
  } catch (const YAML::Exception&) {
    fail(ctx + name, "expected true or false");
  }
}

std::string text(const YAML::Node& map, const char* name, const std::string& fallback, const std::string& ctx) {
  const YAML::Node n = map[name];
  if (!n || n.IsNull()) return fallback;
  if (!n.IsScalar()) fail(ctx + name, "expected a string");
  return n.as<std::string>();
}

std::vector<double> numbers(const YAML::Node& n, const std::string& key, size_t count) {
  if (!n.IsSequence() || n.size() != count) fail(key, "expected a list of " + std::to_string(count) + " numbers");
  std::vector<double> out;
  for (size_t i = 0; i < count; ++i) {
    const std::string item = key + "[" + std::to_string(i) + "]";
    out.push_back(getReal(n[i], item));
    checkMagnitude(out.back(), item);
  }
  return out;
}

Vec2 vec2(const YAML::Node& map, const char* name, Vec2 fallback, const std::string& ctx) {
  const YAML::Node n = map[name];
  if (!n || n.IsNull()) return fallback;
  const auto v = numbers(n, ctx + name, 2);
  return {v[0], v[1]};
}

Vec3 vec3(const YAML::Node& map, const char* name, Vec3 fallback, const std::string& ctx) {
  const YAML::Node n = map[name];
  if (!n || n.IsNull()) return fallback;
  const auto v = numbers(n, ctx + name, 3);
  return {v[0], v[1], v[2]};
}

cv::Scalar color(const YAML::Node& map, const char* name, cv::Scalar fallback, const std::string& ctx) {
  const YAML::Node n = map[name];
  if (!n || n.IsNull()) return fallback;
  const auto v = numbers(n, ctx + name, 3);
  for (double c : v)
    if (c < 0 || c > 255) fail(ctx + name, "colour components must be in 0..255");
  return cv::Scalar(v[0], v[1], v[2]);
}

void checkKeys(const YAML::Node& map, const std::string& ctx, std::initializer_list<const char*> allowed) {
  if (!map) return;
  if (!map.IsMap()) fail(ctx.empty() ? "scenario" : ctx.substr(0, ctx.size() - 1), "expected a map");
  for (const auto& kv : map) {
    const std::string key = kv.first.as<std::string>();
    bool ok = false;
    for (const char* a : allowed) ok = ok || key == a;
    if (!ok) {
      std::string list;
      for (const char* a : allowed) list += std::string(list.empty() ? "" : ", ") + a;
      fail(ctx + key, "unknown key (allowed: " + list + ")");
    }
  }
}

Material material(const std::string& name, const std::string& key) {
  static const std::map<std::string, Material> kMap = {
      {"grass", Material::kGrass},       {"soil", Material::kSoil},         {"asphalt", Material::kAsphalt},
      {"gravel", Material::kGravel},     {"concrete", Material::kConcrete}, {"marking", Material::kMarking}};
  const auto it = kMap.find(name);
  if (it == kMap.end()) fail(key, "unknown texture '" + name + "' (grass, soil, asphalt, gravel, concrete, marking)");
  return it->second;
}

std::string substitute(std::string s, const std::string& data_dir, const std::string& key) {
  size_t pos = 0;
  while ((pos = s.find("${", pos)) != std::string::npos) {
    const size_t end = s.find('}', pos);
    if (end == std::string::npos) fail(key, "unterminated ${ in '" + s + "'");
    const std::string var = s.substr(pos + 2, end - pos - 2);
    std::string value;
    if (var == "data_dir") {
      value = data_dir;
    } else {
      const char* env = std::getenv(var.c_str());
      if (!env) fail(key, "environment variable " + var + " is not set (in '" + s + "')");
      value = env;
    }
    s.replace(pos, end - pos + 1, value);
    pos += value.size();
  }
  return s;
}

std::string resolvePath(const std::string& raw, const std::string& base_dir, const std::string& data_dir,
                        const std::string& key) {
  std::filesystem::path p(substitute(raw, data_dir, key));
  if (p.is_relative() && !base_dir.empty()) p = std::filesystem::path(base_dir) / p;
  return p.lexically_normal().string();
}

}  // namespace safeland::sim::detail
