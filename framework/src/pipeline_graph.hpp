#pragma once
// Internal: the pipeline graph after parsing and validation, before stages are constructed.
#include <algorithm>
#include <memory>
#include <string>
#include <vector>

#include "safeland/framework/config_error.hpp"
#include "safeland/framework/pipeline.hpp"
#include "safeland/framework/plugin_loader.hpp"

namespace safeland::detail {

struct GraphStream {
  std::string name;  ///< "<stage>.<port>" unless renamed under outputs:
  StreamType type = StreamType::kFrame;
  int producer = -1;  ///< index into GraphStage
};

struct GraphStage {
  std::string name;
  std::string type_id;
  SourceLocation where;
  /// The type's descriptor: its opened library's, or its manifest's when the stage is not
  /// constructed (constructsStage), so that its library is never opened. Owned by the loader.
  const StageDescriptor* descriptor = nullptr;
  Params params;
  std::vector<int> input_streams;   ///< per descriptor input port, -1 = not wired
  std::vector<int> output_streams;  ///< per descriptor output port
  /// `deadline_ms:` as given: -1 = not given (the kind's default applies), 0 = `off`, else ms.
  double deadline_ms = -1.0;
};

struct Graph {
  std::string file;
  std::vector<std::string> plugin_paths;  ///< from the YAML, absolute
  std::vector<GraphStage> stages;         ///< in execution order (sources first, sinks last)
  std::vector<GraphStream> streams;
  int threads = 0;  ///< `threads:` in the file; 0 = not given or `auto` (the number of cores)
};

/// Whether a load with `options` constructs (and so opens the library of) a stage of `kind`.
inline bool constructsStage(const LoadOptions& options, StageKind kind) {
  return options.construct_stages &&
         (options.construct_only.empty() ||
          std::find(options.construct_only.begin(), options.construct_only.end(), kind) != options.construct_only.end());
}

/// Parse YAML text, apply overrides, load from the search path into `loader` the plugins of the
/// stages it constructs, validate everything (the other stages against their manifests). Returns
/// false with every problem in `errors`.
bool buildGraph(const std::string& yaml_text, const std::string& file, const LoadOptions& options,
                PluginLoader& loader, Graph& graph, std::vector<ConfigError>& errors);

}  // namespace safeland::detail
