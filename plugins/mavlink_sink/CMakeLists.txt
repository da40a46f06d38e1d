# safeland.sink.mavlink: the decision to an autopilot over MAVLink (issue 15, part 3).
safeland_add_plugin(NAME mavlink_sink SOURCES src/mavlink_sink.cpp LIBRARIES safeland::mavlink)
if(SAFELAND_BUILD_TESTS)
  # Without node: the conversions and the sink against a second Link on UDP loopback.
  safeland_add_plugin_test(NAME mavlink_sink_test SOURCES tests/mavlink_sink_test.cpp LIBRARIES safeland::mavlink GTest::gmock)
  add_dependencies(mavlink_sink_test safeland_plugin_mavlink_sink)
  target_include_directories(mavlink_sink_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  # Against node-mavlink (tests/mavlink_peer/listen.js); skips without node or its node_modules.
  safeland_add_plugin_test(NAME mavlink_sink_peer_test SOURCES tests/mavlink_sink_peer_test.cpp
    LIBRARIES safeland::mavlink nlohmann_json::nlohmann_json GTest::gmock)
  add_dependencies(mavlink_sink_peer_test safeland_plugin_mavlink_sink)
  target_include_directories(mavlink_sink_peer_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(mavlink_sink_peer_test PRIVATE safeland::mavlink_node_peer)
endif()
# The contract suite runs the sink with its defaults, whose endpoint sends to 127.0.0.1:14550 (a
# ground station's port on this machine): there it listens on a port the system picks instead, so
# nothing leaves the process (udpin sends nothing before a datagram arrives).
set_property(GLOBAL APPEND PROPERTY SAFELAND_CONTRACT_SET "safeland.sink.mavlink.endpoint=udpin:127.0.0.1:0")
