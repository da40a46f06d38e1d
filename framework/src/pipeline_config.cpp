// Parsing and validation of pipeline YAML files. Every problem is collected (never the first one
// only) with file:line:col, and unknown keys are errors with a "did you mean" hint.
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <map>
#include <mutex>
#include <set>

#include <fmt/format.h>
#include <spdlog/spdlog.h>
#include <yaml-cpp/yaml.h>

#include "safeland/output_paths.hpp"
#include "safeland/yaml_checks.hpp"

#include "pipeline_graph.hpp"

namespace safeland::detail {

namespace fs = std::filesystem;

namespace {

/// Logs a warning once per process: the evaluation tools load the same pipeline for every mission,
/// from several threads, and one deprecation warning per file position is enough.
void warnOnce(const std::string& message) {
  static std::mutex mutex;
  static std::set<std::string> said;
  {
    std::lock_guard<std::mutex> lock(mutex);
    if (!said.insert(message).second) return;
  }
  spdlog::warn("{}", message);
}

constexpr int kSchemaVersion = 1;

/// `path` is `folder` or lies below it (both absolute and canonical).
bool isWithin(const fs::path& path, const fs::path& folder) {
  auto p = path.begin();
  for (auto f = folder.begin(); f != folder.end(); ++f, ++p) {
    if (f->empty()) continue;  // a trailing separator
    if (p == path.end() || *p != *f) return false;
  }
  return true;
}

// Decode a scalar without exceptions. (Note for yaml-cpp users: `it->second` on a map iterator is a
// member of a temporary; keep a copy of the Node, never a reference, or ASan reports use-after-scope.)
template <typename T>
bool decode(const YAML::Node& node, T& out) {
  return node.IsScalar() && YAML::convert<T>::decode(node, out);
}

struct Wire {
  std::string port;
  std::string stream;
  SourceLocation where;
};

struct RawParam {
  std::string name;
  YAML::Node value;
  SourceLocation where;
  std::string base_dir;  ///< for relative paths
};

struct RawPluginPath {
  std::string given;  ///< as written in the file
  std::string path;   ///< absolute, normalised
  SourceLocation where;
};

struct RawStage {
  std::string name;
  SourceLocation where;
  std::string plugin;
  SourceLocation plugin_where;
  std::vector<Wire> inputs;
  std::vector<Wire> outputs;
  std::vector<RawParam> params;
  bool has_inputs_key = false;
  double deadline_ms = -1.0;  ///< -1 = not given, 0 = off
  SourceLocation deadline_where;
};

class Parser {
 public:
  Parser(std::string file, std::vector<ConfigError>& errors) : file_(std::move(file)), errors_(errors) {
    base_dir_ = fs::absolute(fs::path(file_)).parent_path().string();
  }

  SourceLocation at(const YAML::Node& node) const {
    const YAML::Mark mark = node.Mark();
    return {file_, mark.line + 1, mark.column + 1};
  }
  void error(const SourceLocation& where, std::string message) { errors_.push_back({where, std::move(message)}); }

  void unknownKey(const YAML::Node& key, const std::string& context, const std::vector<std::string>& known) {
    const std::string name = key.Scalar();
    std::string message = fmt::format("unknown key '{}' in {}", name, context);
    if (const std::string hint = didYouMean(name, known); !hint.empty()) message += fmt::format(" (did you mean '{}'?)", hint);
    else message += fmt::format(" (allowed: {})", fmt::join(known, ", "));
    error(at(key), message);
  }

  const std::string& baseDir() const { return base_dir_; }

  bool parse(const std::string& text, std::vector<RawStage>& stages, std::vector<RawPluginPath>& plugin_paths, int& threads) {
    YAML::Node root;
    try {
      root = YAML::Load(text);
    } catch (const YAML::Exception& e) {
      error({file_, e.mark.line + 1, e.mark.column + 1}, "YAML syntax error: " + e.msg);
      return false;
    }
    if (!root.IsMap()) {
      error({file_, 0, 0}, "a pipeline file must be a YAML mapping with schema_version and stages");
      return false;
    }
    if (checkYamlStructure(root, [&](const YAML::Node& node, const std::string& message) { error(at(node), message); }) > 0)
      return false;
    const std::vector<std::string> top_keys = {"schema_version", "description", "plugin_paths", "threads", "stages"};
    bool have_version = false, have_stages = false;
    for (auto it = root.begin(); it != root.end(); ++it) {
      const std::string key = it->first.Scalar();
      const YAML::Node value = it->second;  // a copy: it-> yields a temporary
      if (key == "schema_version") {
        have_version = true;
        int version = 0;
        if (!decode(value, version)) {
          error(at(value), "schema_version must be an integer");
          continue;
        }
        if (version != kSchemaVersion)
          error(at(value), fmt::format("unsupported schema_version {} (this safeland reads {})", version, kSchemaVersion));
      } else if (key == "description") {
        if (!value.IsScalar()) error(at(value), "description must be a string");
      } else if (key == "plugin_paths") {
        if (!value.IsSequence()) {
          error(at(value), "plugin_paths must be a list of directories");
          continue;
        }
        for (const auto& entry : value) {
          if (!entry.IsScalar()) {
            error(at(entry), "plugin_paths entries must be strings");
            continue;
          }
          fs::path p = entry.Scalar();
          plugin_paths.push_back({entry.Scalar(), (p.is_absolute() ? p : fs::path(base_dir_) / p).lexically_normal().string(), at(entry)});
        }
      } else if (key == "threads") {
        int n = 0;
        if (value.IsScalar() && value.Scalar() == "auto") {
          threads = 0;
        } else if (!decode(value, n) || n < 1 || n > kMaxGraphThreads) {
          error(at(value), fmt::format("threads must be 'auto' (the number of cores) or an integer from 1 (serial) to {}, not '{}'",
                                       kMaxGraphThreads, value.IsScalar() ? value.Scalar() : "a " + std::string(value.IsMap() ? "mapping" : "list")));
        } else {
          threads = n;
        }
      } else if (key == "stages") {
        have_stages = true;
        parseStages(value, stages);
      } else {
        unknownKey(it->first, "the pipeline file", top_keys);
      }
    }
    if (!have_version) error({file_, 1, 1}, "missing 'schema_version' (add 'schema_version: 1')");
    if (!have_stages) error({file_, 1, 1}, "missing 'stages'");
    return true;
  }

 private:
  void parseWires(const YAML::Node& node, const std::string& what, const std::string& stage, std::vector<Wire>& wires) {
    if (!node.IsMap()) {
      error(at(node), fmt::format("{} of stage '{}' must map port names to stream names, e.g. {{frame: camera.frame}}", what, stage));
      return;
    }
    for (auto it = node.begin(); it != node.end(); ++it) {
      if (!it->second.IsScalar()) {
        error(at(it->second), fmt::format("{} '{}' of stage '{}' must name one stream", what, it->first.Scalar(), stage));
        continue;
      }
      wires.push_back({it->first.Scalar(), it->second.Scalar(), at(it->second)});
    }
  }

  void parseStages(const YAML::Node& node, std::vector<RawStage>& stages) {
    if (!node.IsMap()) {
      error(at(node), "stages must be a mapping from stage instance names to stage blocks");
      return;
    }
    const std::vector<std::string> stage_keys = {"plugin", "inputs", "outputs", "params", "deadline_ms"};
    for (auto it = node.begin(); it != node.end(); ++it) {
      RawStage stage;
      stage.name = it->first.Scalar();
      stage.where = at(it->first);
      if (stage.name.empty() || stage.name.find_first_of(". =") != std::string::npos)
        error(stage.where, fmt::format("stage name '{}' must be non-empty and contain no '.', ' ' or '='", stage.name));
      const YAML::Node block = it->second;
      if (!block.IsMap()) {
        error(at(block), fmt::format("stage '{}' must be a mapping with at least 'plugin:'", stage.name));
        continue;
      }
      for (auto kv = block.begin(); kv != block.end(); ++kv) {
        const std::string key = kv->first.Scalar();
        const YAML::Node value = kv->second;
        if (key == "plugin") {
          if (!value.IsScalar()) error(at(value), "plugin must be a type id such as safeland.detector.canny_plz");
          else {
            stage.plugin = value.Scalar();
            stage.plugin_where = at(value);
          }
        } else if (key == "inputs") {
          stage.has_inputs_key = true;
          parseWires(value, "input", stage.name, stage.inputs);
        } else if (key == "outputs") {
          parseWires(value, "output", stage.name, stage.outputs);
        } else if (key == "deadline_ms") {
          stage.deadline_where = at(value);
          double ms = 0.0;
          if (value.IsScalar() && value.Scalar() == "off") {
            stage.deadline_ms = 0.0;
          } else if (!decode(value, ms) || !std::isfinite(ms) || ms < 1.0 || ms > kMaxDeadlineMs) {
            error(at(value), fmt::format("stage '{}': deadline_ms must be a time in milliseconds from 1 to {:g}, or 'off' "
                                         "(no watchdog for this stage), not '{}'", stage.name, kMaxDeadlineMs,
                                         value.IsScalar() ? value.Scalar() : "a " + std::string(value.IsMap() ? "mapping" : "list")));
          } else {
            stage.deadline_ms = ms;
          }
        } else if (key == "params") {
          if (value.IsNull()) continue;
          if (!value.IsMap()) {
            error(at(value), fmt::format("params of stage '{}' must be a mapping", stage.name));
            continue;
          }
          for (auto p = value.begin(); p != value.end(); ++p)
            stage.params.push_back({p->first.Scalar(), p->second, at(p->first), base_dir_});
        } else {
          unknownKey(kv->first, fmt::format("stage '{}'", stage.name), stage_keys);
        }
      }
      if (stage.plugin.empty() && block.IsMap() && !block["plugin"]) error(stage.where, fmt::format("stage '{}' has no 'plugin:'", stage.name));
      stages.push_back(std::move(stage));
    }
  }

  std::string file_;
  std::string base_dir_;
  std::vector<ConfigError>& errors_;
};

void applyOverrides(const std::vector<std::string>& overrides, std::vector<RawStage>& stages,
                    std::vector<ConfigError>& errors) {
  std::vector<std::string> stage_names;
  for (const auto& s : stages) stage_names.push_back(s.name);
  const std::string cwd = fs::current_path().string();
  for (const auto& text : overrides) {
    const SourceLocation where{"--set " + text, 0, 0};
    const auto eq = text.find('=');
    const auto dot = text.find('.');
    if (eq == std::string::npos || dot == std::string::npos || dot > eq) {
      errors.push_back({where, "expected --set stage.param=value"});
      continue;
    }
    const std::string stage_name = text.substr(0, dot);
    const std::string param = text.substr(dot + 1, eq - dot - 1);
    const std::string value = text.substr(eq + 1);
    auto it = std::find_if(stages.begin(), stages.end(), [&](const RawStage& s) { return s.name == stage_name; });
    if (it == stages.end()) {
      std::string message = fmt::format("no stage named '{}'", stage_name);
      if (const auto hint = didYouMean(stage_name, stage_names); !hint.empty()) message += fmt::format(" (did you mean '{}'?)", hint);
      errors.push_back({where, message});
      continue;
    }
    YAML::Node node;
    try {
      node = YAML::Load(value);
    } catch (const YAML::Exception& e) {
      errors.push_back({where, "value is not valid YAML: " + e.msg});
      continue;
    }
    if (value.empty()) node = YAML::Node(std::string());
    auto p = std::find_if(it->params.begin(), it->params.end(), [&](const RawParam& r) { return r.name == param; });
    if (p != it->params.end()) *p = {param, node, where, cwd};
    else it->params.push_back({param, node, where, cwd});
  }
}

std::string convertParam(const ParamSpec& spec, const RawParam& raw, ParamValue& out) {
  const YAML::Node& node = raw.value;
  if (!node.IsScalar()) return fmt::format("expected a {} value, got a {}", toString(spec.type), node.IsSequence() ? "list" : node.IsMap() ? "mapping" : "null");
  bool b = false;
  long long i = 0;
  double d = 0.0;
  bool decoded = true;
  switch (spec.type) {
    case ParamType::kBool: decoded = decode(node, b), out = b; break;
    case ParamType::kInt: decoded = decode(node, i), out = i; break;
    case ParamType::kDouble: decoded = decode(node, d), out = d; break;
    case ParamType::kString: out = node.Scalar(); break;
    case ParamType::kPath: {
      fs::path p = node.Scalar();
      out = p.empty() || p.is_absolute() ? p.string() : (fs::path(raw.base_dir) / p).lexically_normal().string();
      break;
    }
  }
  if (!decoded) return fmt::format("'{}' is not a valid {}", node.Scalar(), toString(spec.type));
  if (spec.isDeprecatedUnset(out)) return {};  // the old sentinel: the caller drops it, before the range applies
  return checkParamValue(spec, out);
}

}  // namespace

// Two output-file parameters (ParamSpec::unit kOutputFileUnit / kOutputFolderUnit, output_paths.hpp)
// of one stage or of two must not name the same file, nor a file and a name inside it: two sinks
// would overwrite or truncate each other's output. Checked here, before any sink is constructed,
// on the names as given (relative to the output directory; each sink refuses '..' and absolute
// names itself).
static void checkOutputFiles(const std::vector<RawStage>& raw, const std::vector<GraphStage>& stages,
                      std::vector<ConfigError>& errors) {
  struct Output {
    std::string stage, param;
    std::filesystem::path name;  // lexically normal
    bool folder = false;
    SourceLocation where;
  };
  std::vector<Output> outputs;
  for (std::size_t s = 0; s < stages.size() && s < raw.size(); ++s) {
    const GraphStage& g = stages[s];
    if (!g.descriptor) continue;
    for (const ParamSpec& spec : g.descriptor->params) {
      if (spec.unit != kOutputFileUnit && spec.unit != kOutputFolderUnit) continue;
      if (!g.params.has(spec.name)) continue;
      const ParamValue& value = g.params.values().at(spec.name);
      if (!std::holds_alternative<std::string>(value) || std::get<std::string>(value).empty()) continue;
      Output o{g.name, spec.name, std::filesystem::path(std::get<std::string>(value)).lexically_normal(),
               spec.unit == kOutputFolderUnit, raw[s].where};
      for (const auto& p : raw[s].params)
        if (p.name == spec.name) o.where = p.where;
      outputs.push_back(std::move(o));
    }
  }
  // a lies inside b: b's components are a prefix of a's.
  auto inside = [](const std::filesystem::path& a, const std::filesystem::path& b) {
    auto ia = a.begin();
    for (auto ib = b.begin(); ib != b.end(); ++ib, ++ia)
      if (ia == a.end() || *ia != *ib) return false;
    return ia != a.end();
  };
  for (std::size_t j = 1; j < outputs.size(); ++j)
    for (std::size_t i = 0; i < j; ++i) {
      const Output& a = outputs[i];
      const Output& b = outputs[j];
      std::string clash;
      if (a.name == b.name) clash = "names the same output file as";
      else if (!a.folder && inside(b.name, a.name)) clash = "names a path inside the output file of";
      else if (!b.folder && inside(a.name, b.name)) clash = "names the output file that contains the path given by";
      if (clash.empty()) continue;
      const std::string line = a.where.line > 0 ? fmt::format(", line {}", a.where.line) : "";
      errors.push_back({b.where, fmt::format("stage '{}': parameter '{}' ('{}') {} stage '{}' parameter '{}' ('{}'{}): "
                                             "two outputs would overwrite each other; give one of them another name",
                                             b.stage, b.param, b.name.string(), clash, a.stage, a.param,
                                             a.name.string(), line)});
    }
}

bool buildGraph(const std::string& yaml_text, const std::string& file, const LoadOptions& options,
                PluginLoader& loader, Graph& graph, std::vector<ConfigError>& errors) {
  const std::size_t errors_before = errors.size();
  graph.file = file;
  std::vector<RawStage> raw;
  Parser parser(file, errors);
  std::vector<RawPluginPath> yaml_plugin_paths;
  if (!parser.parse(yaml_text, raw, yaml_plugin_paths, graph.threads)) return false;
  applyOverrides(options.overrides, raw, errors);

  // Plugin folders a pipeline file names must lie inside the file's own folder tree (symbolic links
  // resolved), or inside a folder the user allowed with --allow-plugin-path: a pipeline file from
  // elsewhere must not be able to make safeland run code from anywhere.
  std::vector<SourceLocation> yaml_where;
  {
    std::error_code ec;
    const fs::path base = fs::weakly_canonical(parser.baseDir(), ec);
    for (const auto& entry : yaml_plugin_paths) {
      const fs::path resolved = fs::weakly_canonical(entry.path, ec);
      bool allowed = isWithin(resolved, base);
      for (const auto& dir : options.allowed_plugin_paths)
        if (!allowed) allowed = isWithin(resolved, fs::weakly_canonical(fs::absolute(dir, ec), ec));
      if (!allowed) {
        errors.push_back({entry.where, fmt::format("plugin_paths entry '{}' ({}) lies outside the pipeline file's folder {}: "
                                                   "a pipeline file may name plugin folders only inside its own folder tree; "
                                                   "allow this one with --allow-plugin-path {}",
                                                   entry.given, resolved.string(), base.string(), resolved.string())});
        continue;
      }
      graph.plugin_paths.push_back(entry.path);
      yaml_where.push_back(entry.where);
    }
  }

  // Read every search folder's manifests (no library is opened), then open only the libraries
  // that provide the types of the stages this load constructs; the other stages are validated
  // against the descriptors in their manifests (`safeland detect` opens no source, sink, ...).
  const std::vector<std::string> search_path = pluginSearchPath(options.plugin_paths, graph.plugin_paths);
  loader.scanDirectories(search_path);
  for (const auto& problem : loader.problems()) {
    const std::size_t yaml_index = problem.folder - options.plugin_paths.size();
    const bool from_yaml = problem.folder >= options.plugin_paths.size() && yaml_index < yaml_where.size();
    errors.push_back({from_yaml ? yaml_where[yaml_index] : SourceLocation{file, 0, 0}, problem.message});
  }
  std::vector<std::string> opened_types;
  for (const auto& r : raw) {
    if (r.plugin.empty()) continue;
    const StageDescriptor* described = loader.describe(r.plugin);
    if (!described || constructsStage(options, described->kind)) opened_types.push_back(r.plugin);
  }
  const std::map<std::string, std::string> not_loaded = loader.loadTypes(opened_types);

  // Stages: plugin types and parameters.
  std::set<std::string> seen_names;
  const std::vector<std::string> known_ids = loader.offeredTypeIds();
  std::vector<GraphStage> stages;
  for (const auto& r : raw) {
    GraphStage g;
    g.name = r.name;
    g.type_id = r.plugin;
    g.where = r.where;
    g.deadline_ms = r.deadline_ms;
    if (!seen_names.insert(r.name).second) errors.push_back({r.where, fmt::format("stage '{}' is defined twice", r.name)});
    if (!r.plugin.empty()) {
      if (!not_loaded.count(r.plugin)) g.descriptor = loader.describe(r.plugin);
      if (!g.descriptor) {
        if (auto it = not_loaded.find(r.plugin); it != not_loaded.end() && !it->second.empty()) {
          errors.push_back({r.plugin_where, fmt::format("stage '{}': plugin '{}' cannot be loaded: {}", r.name, r.plugin, it->second)});
          stages.push_back(std::move(g));
          continue;
        }
        std::string message = fmt::format("stage '{}': unknown plugin '{}'", r.name, r.plugin);
        if (const auto hint = didYouMean(r.plugin, known_ids); !hint.empty()) message += fmt::format(" (did you mean '{}'?)", hint);
        message += fmt::format("; searched: {}", fmt::join(loader.searchedDirectories(), ":"));
        errors.push_back({r.plugin_where, message});
      }
    }
    if (g.descriptor && r.deadline_ms >= 0.0 &&
        (g.descriptor->kind == StageKind::kSource || g.descriptor->kind == StageKind::kSink))
      errors.push_back({r.deadline_where, fmt::format("stage '{}' is a {}: deadline_ms applies to processing stages only (the "
                                                      "source and the sinks run on the runner's own thread, unwatched)",
                                                      r.name, toString(g.descriptor->kind))});
    if (g.descriptor) {
      const auto& schema = g.descriptor->params;
      Params params = Params::defaults(schema, r.name);
      std::vector<std::string> names;
      for (const auto& spec : schema) names.push_back(spec.name);
      for (const auto& p : r.params) {
        auto spec = std::find_if(schema.begin(), schema.end(), [&](const ParamSpec& s) { return s.name == p.name; });
        if (spec == schema.end()) {
          std::string message = fmt::format("stage '{}': unknown parameter '{}' for {}", r.name, p.name, r.plugin);
          if (const auto hint = didYouMean(p.name, names); !hint.empty()) message += fmt::format(" (did you mean '{}'?)", hint);
          errors.push_back({p.where, message});
          continue;
        }
        ParamValue value;
        if (const std::string problem = convertParam(*spec, p, value); !problem.empty()) {
          const std::string unit = spec->unit.empty() ? "" : fmt::format(" [{}]", spec->unit);
          errors.push_back({p.where, fmt::format("stage '{}': parameter '{}'{}: {}", r.name, p.name, unit, problem)});
          continue;
        }
        if (spec->isDeprecatedUnset(value)) {
          // Users' files still spell "unset" the old way: accepted for now, as if left out.
          warnOnce(ConfigError{p.where, deprecatedUnsetMessage(r.name, *spec, value)}.format());
          continue;
        }
        params.set(p.name, value);
      }
      g.params = std::move(params);
    }
    stages.push_back(std::move(g));
  }
  checkOutputFiles(raw, stages, errors);

  // Streams: one producer each.
  std::map<std::string, int> stream_index;
  for (std::size_t s = 0; s < stages.size(); ++s) {
    if (!stages[s].descriptor) continue;
    const auto& outputs = stages[s].descriptor->outputs;
    std::vector<std::string> port_names;
    for (const auto& port : outputs) port_names.push_back(port.name);
    for (const auto& wire : raw[s].outputs)
      if (std::none_of(outputs.begin(), outputs.end(), [&](const PortSpec& p) { return p.name == wire.port; })) {
        std::string message = fmt::format("stage '{}' ({}) has no output port '{}'", stages[s].name, stages[s].type_id, wire.port);
        if (const auto hint = didYouMean(wire.port, port_names); !hint.empty()) message += fmt::format(" (did you mean '{}'?)", hint);
        errors.push_back({wire.where, message});
      }
    for (const auto& port : outputs) {
      std::string name = stages[s].name + "." + port.name;
      SourceLocation where = stages[s].where;
      for (const auto& wire : raw[s].outputs)
        if (wire.port == port.name) {
          name = wire.stream;
          where = wire.where;
        }
      if (auto it = stream_index.find(name); it != stream_index.end()) {
        errors.push_back({where, fmt::format("stream '{}' has two producers: stage '{}' and stage '{}'", name,
                                             graph.streams[it->second].producer >= 0 ? stages[graph.streams[it->second].producer].name : "?",
                                             stages[s].name)});
        stages[s].output_streams.push_back(it->second);
        continue;
      }
      stream_index[name] = static_cast<int>(graph.streams.size());
      stages[s].output_streams.push_back(static_cast<int>(graph.streams.size()));
      graph.streams.push_back({name, port.type, static_cast<int>(s)});
    }
  }

  // Inputs: ports exist, streams exist, types match, required ports connected.
  std::vector<std::string> stream_names;
  for (const auto& st : graph.streams) stream_names.push_back(st.name);
  int sources = 0;
  for (std::size_t s = 0; s < stages.size(); ++s) {
    GraphStage& g = stages[s];
    if (!g.descriptor) continue;
    const auto& d = *g.descriptor;
    if (d.kind == StageKind::kSource) ++sources;
    if (d.kind == StageKind::kSink && !raw[s].inputs.empty()) {
      errors.push_back({raw[s].inputs.front().where, fmt::format("stage '{}' is a sink: sinks see every stream and take no inputs", g.name)});
      continue;
    }
    g.input_streams.assign(d.inputs.size(), -1);
    std::vector<std::string> port_names;
    for (const auto& port : d.inputs) port_names.push_back(port.name);
    for (const auto& wire : raw[s].inputs) {
      auto port = std::find_if(d.inputs.begin(), d.inputs.end(), [&](const PortSpec& p) { return p.name == wire.port; });
      if (port == d.inputs.end()) {
        std::string message = fmt::format("stage '{}' ({}) has no input port '{}'", g.name, g.type_id, wire.port);
        if (const auto hint = didYouMean(wire.port, port_names); !hint.empty()) message += fmt::format(" (did you mean '{}'?)", hint);
        else message += fmt::format(" (inputs: {})", fmt::join(port_names, ", "));
        errors.push_back({wire.where, message});
        continue;
      }
      auto stream = stream_index.find(wire.stream);
      if (stream == stream_index.end()) {
        std::string message = fmt::format("stage '{}': input '{}' names stream '{}', which no stage produces", g.name, wire.port, wire.stream);
        if (const auto hint = didYouMean(wire.stream, stream_names); !hint.empty()) message += fmt::format(" (did you mean '{}'?)", hint);
        errors.push_back({wire.where, message});
        continue;
      }
      const GraphStream& st = graph.streams[stream->second];
      if (st.type != port->type) {
        errors.push_back({wire.where, fmt::format("stage '{}': input '{}' expects {}, but stream '{}' carries {}", g.name,
                                                  wire.port, toString(port->type), wire.stream, toString(st.type))});
        continue;
      }
      g.input_streams[port - d.inputs.begin()] = stream->second;
    }
    for (std::size_t i = 0; i < d.inputs.size(); ++i)
      if (!d.inputs[i].optional && g.input_streams[i] < 0 &&
          std::none_of(raw[s].inputs.begin(), raw[s].inputs.end(), [&](const Wire& w) { return w.port == d.inputs[i].name; }))
        errors.push_back({g.where, fmt::format("stage '{}' ({}): input '{}' ({}) is not connected", g.name, g.type_id,
                                               d.inputs[i].name, toString(d.inputs[i].type))});
  }
  if (sources != 1 && errors.size() == errors_before)
    errors.push_back({{file, 0, 0}, fmt::format("a pipeline needs exactly one source stage, found {}", sources)});

  if (errors.size() != errors_before) return false;

  // Execution order: topological over non-delayed edges (Kahn), sinks last; a leftover is a cycle.
  const std::size_t n = stages.size();
  std::vector<std::vector<int>> consumers(n);
  std::vector<int> pending(n, 0);
  for (std::size_t s = 0; s < n; ++s)
    for (std::size_t i = 0; i < stages[s].input_streams.size(); ++i) {
      const int stream = stages[s].input_streams[i];
      if (stream < 0 || stages[s].descriptor->inputs[i].delayed) continue;
      consumers[graph.streams[stream].producer].push_back(static_cast<int>(s));
      ++pending[s];
    }
  std::vector<int> order;
  for (std::size_t s = 0; s < n; ++s)
    if (pending[s] == 0 && stages[s].descriptor->kind != StageKind::kSink) order.push_back(static_cast<int>(s));
  for (std::size_t k = 0; k < order.size(); ++k)
    for (int c : consumers[order[k]])
      if (--pending[c] == 0) order.push_back(c);
  if (order.size() + std::count_if(stages.begin(), stages.end(), [](const GraphStage& g) { return g.descriptor->kind == StageKind::kSink; }) != n) {
    std::vector<std::string> cycle;
    for (std::size_t s = 0; s < n; ++s)
      if (pending[s] > 0) cycle.push_back(stages[s].name);
    errors.push_back({stages[0].where, fmt::format("the stages {} form a cycle (only a source's 'feedback' input may close a loop)",
                                                   fmt::join(cycle, ", "))});
    return false;
  }
  for (std::size_t s = 0; s < n; ++s)
    if (stages[s].descriptor->kind == StageKind::kSink) order.push_back(static_cast<int>(s));

  // Renumber into execution order.
  std::vector<int> new_index(n);
  for (std::size_t k = 0; k < n; ++k) new_index[order[k]] = static_cast<int>(k);
  for (auto& st : graph.streams) st.producer = new_index[st.producer];
  graph.stages.clear();
  for (int s : order) graph.stages.push_back(std::move(stages[s]));
  return true;
}

}  // namespace safeland::detail

namespace safeland {

std::string defaultPluginDirectory();

std::vector<PluginFolder> pluginSearchFolders(const std::vector<std::string>& command_line_paths,
                                              const std::vector<std::string>& yaml_paths) {
  std::vector<PluginFolder> folders;
  for (const auto& p : command_line_paths) folders.push_back({p, "--plugin-path"});
  for (const auto& p : yaml_paths) folders.push_back({p, "plugin_paths"});
  if (const char* env = std::getenv("SAFELAND_PLUGIN_PATH")) {
    std::string list = env;
    std::size_t start = 0;
    while (start <= list.size()) {
      const std::size_t end = std::min(list.find(':', start), list.size());
      if (end > start) folders.push_back({list.substr(start, end - start), "SAFELAND_PLUGIN_PATH"});
      start = end + 1;
    }
  }
  folders.push_back({defaultPluginDirectory(), "default"});
  return folders;
}

std::vector<std::string> pluginSearchPath(const std::vector<std::string>& command_line_paths,
                                          const std::vector<std::string>& yaml_paths) {
  std::vector<std::string> path;
  for (const auto& folder : pluginSearchFolders(command_line_paths, yaml_paths)) path.push_back(folder.path);
  return path;
}

}  // namespace safeland
