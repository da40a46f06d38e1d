# Decision plugins (eta_gap, occupancy_interval, reactive) sharing one mission state machine.
set(SAFELAND_DECISION_CORE
  ${CMAKE_CURRENT_SOURCE_DIR}/src/clearance_rules.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/lane_map.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/mission.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/mission_phases.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/track_memory.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/zone_selection.cpp)

safeland_add_plugin(NAME decision SOURCES src/decision_plugins.cpp ${SAFELAND_DECISION_CORE})

if(SAFELAND_BUILD_TESTS)
  # Rule and state-machine tests compile the core directly (constructed inputs, no other plugin).
  safeland_add_plugin_test(NAME decision_test
    SOURCES tests/clearance_rules_test.cpp tests/mission_test.cpp tests/decision_params_test.cpp ${SAFELAND_DECISION_CORE})
  target_include_directories(decision_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  # Through the real loader, and closed loop with the simulator (skips when a plugin is missing).
  safeland_add_plugin_test(NAME decision_plugin_test SOURCES tests/decision_plugin_test.cpp)
  target_compile_definitions(decision_plugin_test PRIVATE
    SAFELAND_DECISION_CONFIG_DIR="${PROJECT_SOURCE_DIR}/configs"
    SAFELAND_DECISION_README="${CMAKE_CURRENT_SOURCE_DIR}/README.md")
endif()

safeland_add_benchmark(NAME decision_pipeline_bench SOURCES bench/paper_pipeline_bench.cpp LIBRARIES yaml-cpp)
if(TARGET decision_pipeline_bench)
  target_compile_definitions(decision_pipeline_bench PRIVATE
    SAFELAND_DECISION_CONFIG_DIR="${PROJECT_SOURCE_DIR}/configs")
endif()
