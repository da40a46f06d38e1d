safeland_add_plugin(NAME replay SOURCES src/replay_source.cpp src/replay_io.cpp LIBRARIES opencv_videoio fmt::fmt)

# `safeland tlog-to-csv`: a recorded flight (.tlog + video or frames) into this source's telemetry CSV,
# with the live source's telemetry code (safeland::telemetry).
add_library(safeland_tlog STATIC tools/tlog.cpp)
target_include_directories(safeland_tlog PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tools)
target_link_libraries(safeland_tlog PUBLIC safeland::telemetry)
safeland_add_tool(NAME safeland-tlog-to-csv SOURCES tools/tlog_to_csv.cpp
  LIBRARIES safeland_tlog opencv_videoio nlohmann_json::nlohmann_json)

if(SAFELAND_BUILD_TESTS)
  safeland_add_plugin_test(NAME replay_test SOURCES tests/replay_test.cpp LIBRARIES opencv_imgcodecs opencv_videoio opencv_imgproc)
  target_compile_definitions(replay_test PRIVATE SAFELAND_REPLAY_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/tests/data")
  # .tlogs written by our encoder and by node-mavlink (tests/mavlink_peer/tlog.js; that part skips
  # without node), converted by the tool, the CSV read back against the scripted flight.
  safeland_add_plugin_test(NAME tlog_to_csv_test SOURCES tests/tlog_to_csv_test.cpp
    LIBRARIES safeland_tlog opencv_videoio opencv_imgcodecs nlohmann_json::nlohmann_json GTest::gmock)
  target_link_libraries(tlog_to_csv_test PRIVATE safeland::mavlink_node_peer)
  add_dependencies(tlog_to_csv_test safeland-tlog-to-csv safeland_plugin_replay)
  target_compile_definitions(tlog_to_csv_test PRIVATE SAFELAND_TLOG_TOOL="$<TARGET_FILE:safeland-tlog-to-csv>")
endif()
safeland_add_fuzzer(NAME telemetry_csv_fuzz SOURCES fuzz/telemetry_csv_fuzz.cpp src/replay_io.cpp
  LIBRARIES opencv_imgcodecs fmt::fmt CORPUS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/telemetry_csv)
safeland_add_fuzzer(NAME image_decode_fuzz SOURCES fuzz/image_decode_fuzz.cpp src/replay_io.cpp
  LIBRARIES opencv_imgcodecs fmt::fmt CORPUS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/image_decode)
