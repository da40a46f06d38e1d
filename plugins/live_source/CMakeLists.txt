# safeland.source.live: a live camera with MAVLink telemetry (issue 15, part 2).
safeland_add_plugin(NAME live_source SOURCES src/live_source.cpp
  LIBRARIES safeland::telemetry opencv_videoio opencv_imgproc fmt::fmt nlohmann_json::nlohmann_json)
if(SAFELAND_BUILD_TESTS)
  # Telemetry over UDP loopback from a second Link and from node-mavlink (tests/mavlink_peer/send.js),
  # a GStreamer videotestsrc camera, and the end-to-end run with the MAVLink sink read back.
  safeland_add_plugin_test(NAME live_source_test SOURCES tests/live_source_test.cpp
    LIBRARIES safeland::telemetry opencv_videoio opencv_imgcodecs nlohmann_json::nlohmann_json GTest::gmock)
  add_dependencies(live_source_test safeland_plugin_live_source safeland_plugin_mavlink_sink
    safeland_plugin_canny_plz safeland_plugin_decision safeland_plugin_jsonl_sink)
  target_link_libraries(live_source_test PRIVATE safeland::mavlink_node_peer)
endif()
if(SAFELAND_BUILD_BENCHMARKS)
  safeland_add_benchmark(NAME live_source_bench SOURCES bench/live_source_bench.cpp
    LIBRARIES safeland::telemetry)
endif()
