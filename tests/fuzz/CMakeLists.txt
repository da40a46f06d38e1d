# libFuzzer targets of the framework (built with -DSAFELAND_FUZZ=ON: scripts/setup.sh --fuzz).
# Plugin targets live in their plugin folders (plugins/<name>/fuzz/). Seeds: the committed inputs in
# corpus/<target>/ and, for the pipeline loader, the project's own configs/. scripts/fuzz.sh runs them.
set(fuzz_dir ${CMAKE_CURRENT_SOURCE_DIR})

# The YAML dictionary is generated from what this build's plugins declare (type ids, parameter and
# port names, choices; `safeland plugins --json`) and from the loader's own list of keys (what
# `safeland validate` names as allowed), so that no key is written down twice.
set(pipeline_dict ${PROJECT_BINARY_DIR}/fuzz/pipeline.dict)
get_property(plugin_targets GLOBAL PROPERTY SAFELAND_PLUGIN_TARGETS)
add_custom_command(OUTPUT ${pipeline_dict} ${PROJECT_BINARY_DIR}/fuzz/scenario.dict
  COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=0
          python3 ${PROJECT_SOURCE_DIR}/scripts/fuzz_dict.py --safeland $<TARGET_FILE:safeland> --out ${pipeline_dict}
  DEPENDS safeland ${plugin_targets} ${PROJECT_SOURCE_DIR}/scripts/fuzz_dict.py
  COMMENT "Generating the pipeline YAML fuzz dictionary from the plugins' declarations" VERBATIM)
add_custom_target(fuzz_dictionaries ALL DEPENDS ${pipeline_dict})

safeland_add_fuzzer(NAME pipeline_yaml_fuzz SOURCES pipeline_yaml_fuzz.cpp
  CORPUS "${fuzz_dir}/corpus/pipeline_yaml:${PROJECT_SOURCE_DIR}/configs" DICT ${pipeline_dict})
safeland_add_fuzzer(NAME pipeline_set_fuzz SOURCES pipeline_set_fuzz.cpp
  CORPUS ${fuzz_dir}/corpus/pipeline_set DICT ${pipeline_dict})
target_compile_definitions(pipeline_set_fuzz PRIVATE SAFELAND_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
safeland_add_fuzzer(NAME mavlink_fuzz SOURCES mavlink_fuzz.cpp LIBRARIES safeland::mavlink
  CORPUS ${fuzz_dir}/corpus/mavlink)
safeland_add_fuzzer(NAME mavlink_endpoint_fuzz SOURCES mavlink_endpoint_fuzz.cpp LIBRARIES safeland::mavlink
  CORPUS ${fuzz_dir}/corpus/mavlink_endpoint)
get_property(all_fuzz_targets GLOBAL PROPERTY SAFELAND_FUZZ_TARGETS)
foreach(t ${all_fuzz_targets})
  add_dependencies(${t} fuzz_dictionaries)
endforeach()
target_link_libraries(pipeline_yaml_fuzz PRIVATE safeland::framework)
target_link_libraries(pipeline_set_fuzz PRIVATE safeland::framework)

# The list scripts/fuzz.sh reads: "name binary corpus-folders(:-separated) dictionary|-" per line.
get_property(fuzz_lines GLOBAL PROPERTY SAFELAND_FUZZ_TARGET_LINES)
list(JOIN fuzz_lines "\n" fuzz_text)
file(GENERATE OUTPUT ${PROJECT_BINARY_DIR}/fuzz-targets.txt CONTENT "${fuzz_text}\n")

# What scripts/setup.sh --fuzz builds: the fuzz targets, their dictionaries and the plugins the
# loader validates against (not the evaluation tools, which no fuzz target runs).
add_custom_target(safeland_fuzz_all)
add_dependencies(safeland_fuzz_all fuzz_dictionaries ${all_fuzz_targets} ${plugin_targets})
