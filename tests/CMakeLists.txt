# Framework tests. Test-only plugins go to their own folders so users never see them.
set(SAFELAND_TEST_PLUGIN_DIR ${PROJECT_BINARY_DIR}/tests/plugins)
set(SAFELAND_BAD_PLUGIN_DIR ${PROJECT_BINARY_DIR}/tests/bad_plugins)
block()
  set(SAFELAND_PLUGIN_OUTPUT_DIR ${SAFELAND_TEST_PLUGIN_DIR})
  safeland_add_plugin(NAME test_stages SOURCES plugins/test_stages.cpp NO_INSTALL)
  safeland_add_plugin(NAME test_marker SOURCES plugins/marker_plugin.cpp NO_INSTALL)
  set(SAFELAND_PLUGIN_OUTPUT_DIR ${SAFELAND_BAD_PLUGIN_DIR})
  # No manifest can be made for it (the tool refuses its stamp as the loader does).
  safeland_add_plugin(NAME test_wrong_abi SOURCES plugins/wrong_abi_plugin.cpp NO_INSTALL NO_MANIFEST)
endblock()

add_executable(framework_test
  camera_model_test.cpp
  config_validation_test.cpp
  plugin_loader_test.cpp
  plugin_trust_test.cpp
  runner_test.cpp
  parallel_test.cpp
  input_checks_test.cpp
  image_io_test.cpp
  param_table_test.cpp
  cli_test.cpp)
target_link_libraries(framework_test PRIVATE safeland_tools opencv_imgcodecs opencv_imgproc opencv_calib3d yaml-cpp PNG::PNG GTest::gmock GTest::gtest_main)
add_dependencies(framework_test safeland safeland_manifest safeland_plugin_test_stages safeland_plugin_test_marker
  safeland_plugin_test_wrong_abi safeland_plugin_jsonl_sink)
target_compile_definitions(framework_test PRIVATE
  SAFELAND_TEST_PLUGIN_DIR="${SAFELAND_TEST_PLUGIN_DIR}"
  SAFELAND_BAD_PLUGIN_DIR="${SAFELAND_BAD_PLUGIN_DIR}"
  SAFELAND_BUILTIN_PLUGIN_DIR="${SAFELAND_PLUGIN_OUTPUT_DIR}"
  SAFELAND_CLI="$<TARGET_FILE:safeland>"
  SAFELAND_MANIFEST_TOOL="$<TARGET_FILE:safeland_manifest>"
  SAFELAND_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The parallel runner's comparison on the paper's pipelines needs their plugins (skipped otherwise).
set(paper_plugins sim_scene canny_plz terrain motion_tracker quadrant_grid decision jsonl_sink)
set(have_paper_plugins ON)
foreach(p IN LISTS paper_plugins)
  if(TARGET safeland_plugin_${p})
    add_dependencies(framework_test safeland_plugin_${p})
  else()
    set(have_paper_plugins OFF)
  endif()
endforeach()
if(have_paper_plugins)
  target_compile_definitions(framework_test PRIVATE SAFELAND_HAVE_PAPER_PLUGINS)
endif()
gtest_discover_tests(framework_test DISCOVERY_TIMEOUT 60)

# The public depth helper (sdk/depth): header-only, tested on its own.
add_executable(depth_helper_test depth_helper_test.cpp)
target_link_libraries(depth_helper_test PRIVATE safeland::depth GTest::gtest_main)
gtest_discover_tests(depth_helper_test DISCOVERY_TIMEOUT 60)

# Contract suite over every plugin type of this build (see docs/writing-a-plugin.md). The type
# list is only known once the plugins are built, so the suites are filtered by name, one process
# per kind: a plugin that crashes hides only its own kind's results.
# Installed as bin/safeland-contract, so that `safeland contract --gtest_filter='*my_plugin*'` checks
# an out-of-tree plugin against the installed safeland.
add_executable(contract_test contract_test.cpp)
target_link_libraries(contract_test PRIVATE safeland::sdk safeland::testing GTest::gtest_main opencv_imgproc)
set_target_properties(contract_test PROPERTIES OUTPUT_NAME safeland-contract)
install(TARGETS contract_test RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
get_property(safeland_plugin_targets GLOBAL PROPERTY SAFELAND_PLUGIN_TARGETS)
if(safeland_plugin_targets)
  add_dependencies(contract_test ${safeland_plugin_targets})
endif()
# Plugins whose defaults would reach outside the test ask for other values here (global property
# SAFELAND_CONTRACT_SET, "TYPE.PARAM=VALUE" entries; see environmentOverrides() in contract_test.cpp).
get_property(safeland_contract_set GLOBAL PROPERTY SAFELAND_CONTRACT_SET)
string(REPLACE ";" "\\;" safeland_contract_set "${safeland_contract_set}")
foreach(suite IN ITEMS PluginFolder TypeContract FrameStageContract ZoneFilterContract SourceContract DecisionContract SinkContract)
  add_test(NAME contract.${suite} COMMAND contract_test --gtest_filter=${suite}.*:*/${suite}.*)
  set_tests_properties(contract.${suite} PROPERTIES ENVIRONMENT
    "SAFELAND_PLUGIN_PATH=${SAFELAND_PLUGIN_OUTPUT_DIR};SAFELAND_CONTRACT_SET=${safeland_contract_set}")
endforeach()

# A real run's log against the documented JSON schema (docs/log-schema.json), with Debian's
# python3-jsonschema. Needs the simulator and the paper's stages.
find_program(SAFELAND_PYTHON3 python3 PATHS /usr/bin NO_DEFAULT_PATH)
if(SAFELAND_PYTHON3 AND EXISTS ${PROJECT_SOURCE_DIR}/plugins/sim_scene AND EXISTS ${PROJECT_SOURCE_DIR}/plugins/decision)
  set(log_dir ${PROJECT_BINARY_DIR}/tests/log_schema_run)
  add_test(NAME LogSchema.RunLogMatchesDocumentedSchema
    COMMAND sh -c "rm -rf '${log_dir}' && '$<TARGET_FILE:safeland>' run '${CMAKE_CURRENT_SOURCE_DIR}/data/log_schema_pipeline.yaml' --out '${log_dir}' --max-frames 45 --quiet && '${SAFELAND_PYTHON3}' '${CMAKE_CURRENT_SOURCE_DIR}/check_log_schema.py' '${log_dir}' '${PROJECT_SOURCE_DIR}/docs' --expect-type frame ground_truth zones occupancy decision tracks")
endif()

# Every pipeline shipped in configs/ validates (plugins, parameters, graph, output files), so a
# renamed parameter or stage cannot break a file users start from. Needs every plugin.
if(NOT SAFELAND_ONLY_PLUGINS)
  add_test(NAME ShippedConfigs.EveryPipelineValidates
    COMMAND sh -c "status=0; for f in '${PROJECT_SOURCE_DIR}'/configs/*.yaml; do '$<TARGET_FILE:safeland>' validate \"$f\" >/dev/null || { echo \"$f does not validate\"; status=1; }; done; exit $status")
endif()

# safeland::study and the studies of eval-zones and eval-tracker table2 (shards, merge, kill and
# resume) through the tools themselves; a tool that is not built skips its test.
add_executable(study_tools_test study_tools_test.cpp)
target_link_libraries(study_tools_test PRIVATE safeland::study GTest::gtest_main)
if(TARGET safeland-eval)
  target_compile_definitions(study_tools_test PRIVATE SAFELAND_EVAL_TOOL="$<TARGET_FILE:safeland-eval>")
  foreach(tool zones tracker)
    if(TARGET safeland-eval-${tool})
      string(TOUPPER ${tool} upper)
      add_dependencies(study_tools_test safeland-eval safeland-eval-${tool})
      target_compile_definitions(study_tools_test PRIVATE SAFELAND_EVAL_${upper}_TOOL="$<TARGET_FILE:safeland-eval-${tool}>")
    endif()
  endforeach()
  foreach(plugin canny_plz sim_scene motion_tracker)  # what the tools' studies load
    if(TARGET safeland_plugin_${plugin})
      add_dependencies(study_tools_test safeland_plugin_${plugin})
    endif()
  endforeach()
endif()
gtest_discover_tests(study_tools_test DISCOVERY_TIMEOUT 60 PROPERTIES ENVIRONMENT "SAFELAND_PLUGIN_PATH=${SAFELAND_PLUGIN_OUTPUT_DIR}")

# A mission study on a real Dask cluster on 127.0.0.1 (Debian's python3-distributed): two workers,
# one killed mid-unit; the merged study must equal the single-machine run. Skipped (77) without
# distributed. Not in the sanitizer build: it tests the orchestration, and the tools it runs are
# covered there by eval_study_test.
if(SAFELAND_PYTHON3 AND NOT SAFELAND_SANITIZE AND EXISTS ${PROJECT_SOURCE_DIR}/plugins/sim_scene AND EXISTS ${PROJECT_SOURCE_DIR}/plugins/decision)
  add_test(NAME StudyDask.KilledWorkerAndMergedStudyEqualTheSingleRun
    COMMAND ${SAFELAND_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/study_dask_test.py $<TARGET_FILE:safeland> ${PROJECT_SOURCE_DIR}/configs)
  set_tests_properties(StudyDask.KilledWorkerAndMergedStudyEqualTheSingleRun PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900)
  # The same study as a Slurm job array on a throwaway single-node cluster (munged, slurmctld,
  # slurmd started by the test). Skipped (77) without slurm-wlm and munge, or when not root.
  add_test(NAME StudySlurm.JobArrayAndMergeEqualTheSingleRun
    COMMAND ${SAFELAND_PYTHON3} ${CMAKE_CURRENT_SOURCE_DIR}/study_slurm_test.py $<TARGET_FILE:safeland> ${PROJECT_SOURCE_DIR}/configs)
  set_tests_properties(StudySlurm.JobArrayAndMergeEqualTheSingleRun PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 900 RUN_SERIAL TRUE)
endif()
