# `safeland compare`: detector comparison against ground truth, CSV + self-contained HTML (issue 8).
# Builds a tool only; no plugin library.
add_library(safeland_compare_core STATIC src/compare_metrics.cpp src/compare_report.cpp src/compare_study.cpp)
target_include_directories(safeland_compare_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(safeland_compare_core PUBLIC safeland::sdk safeland::study opencv_core opencv_imgproc PRIVATE fmt::fmt)

safeland_add_tool(NAME safeland-compare SOURCES tools/compare.cpp
  LIBRARIES safeland_compare_core yaml-cpp opencv_imgcodecs opencv_imgproc)

if(SAFELAND_BUILD_TESTS)
  safeland_add_plugin_test(NAME compare_metrics_test SOURCES tests/compare_metrics_test.cpp LIBRARIES safeland_compare_core)
  safeland_add_plugin_test(NAME compare_study_test SOURCES tests/compare_study_test.cpp LIBRARIES safeland_compare_core)
  # Opens a generated report in headless Chromium; skips (not fails) when chromium is not installed.
  safeland_add_plugin_test(NAME compare_report_test SOURCES tests/compare_report_test.cpp LIBRARIES safeland_compare_core opencv_imgcodecs)
  # End to end: the tool on a short simulated run; skips when sim_scene or the detectors are not built.
  safeland_add_plugin_test(NAME compare_tool_test SOURCES tests/compare_tool_test.cpp LIBRARIES safeland_compare_core opencv_imgcodecs)
  add_dependencies(compare_tool_test safeland-compare)
  target_compile_definitions(compare_tool_test PRIVATE
    SAFELAND_COMPARE_TOOL="$<TARGET_FILE:safeland-compare>"
    SAFELAND_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
endif()
