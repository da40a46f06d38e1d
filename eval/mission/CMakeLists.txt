# `safeland eval-mission` (seeded closed-loop missions scored against the simulator's truth) and
# `safeland eval` (merge the shards of a study, sweep a parameter grid); docs/mission-evaluation.md.
safeland_add_tool(NAME safeland-eval-mission SOURCES eval_mission.cpp mission_rows.cpp LIBRARIES yaml-cpp safeland::study)
safeland_add_tool(NAME safeland-eval SOURCES eval_tool.cpp mission_rows.cpp sweep.cpp LIBRARIES yaml-cpp safeland::study)

if(SAFELAND_BUILD_TESTS)
  # Mission studies: the row format, and shards, merge and resume end to end through the tools.
  safeland_add_plugin_test(NAME eval_study_test SOURCES tests/eval_study_test.cpp mission_rows.cpp sweep.cpp LIBRARIES yaml-cpp safeland::study)
  target_include_directories(eval_study_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  add_dependencies(eval_study_test safeland-eval-mission safeland-eval)
  target_compile_definitions(eval_study_test PRIVATE
    SAFELAND_CONFIG_DIR="${PROJECT_SOURCE_DIR}/configs"
    SAFELAND_EVAL_MISSION_TOOL="$<TARGET_FILE:safeland-eval-mission>"
    SAFELAND_EVAL_TOOL="$<TARGET_FILE:safeland-eval>")
endif()
