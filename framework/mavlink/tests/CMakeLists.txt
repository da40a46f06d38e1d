# Codec tests (no node needed) and the test against an independent implementation
# (node-mavlink in tests/mavlink_peer, installed by scripts/setup.sh; skipped when absent).
add_executable(mavlink_test mavlink_test.cpp)
target_link_libraries(mavlink_test PRIVATE safeland_mavlink GTest::gtest_main)
target_compile_definitions(mavlink_test PRIVATE SAFELAND_MAVLINK_TEST_DATA="${CMAKE_CURRENT_SOURCE_DIR}/data")
gtest_discover_tests(mavlink_test DISCOVERY_TIMEOUT 60)

add_executable(mavlink_peer_test mavlink_peer_test.cpp)
target_link_libraries(mavlink_peer_test PRIVATE safeland_mavlink safeland_mavlink_node_peer nlohmann_json::nlohmann_json GTest::gtest_main)
gtest_discover_tests(mavlink_peer_test DISCOVERY_TIMEOUT 60)

# The link (UDP loopback on ports the system picks) and the NED-to-ground transform.
add_executable(mavlink_link_test link_test.cpp)
target_link_libraries(mavlink_link_test PRIVATE safeland_mavlink GTest::gmock GTest::gtest_main)
gtest_discover_tests(mavlink_link_test DISCOVERY_TIMEOUT 60)

# Message signing (OpenSSL's SHA-256 inside the codec; node-mavlink checks it in mavlink_peer_test).
add_executable(mavlink_signing_test signing_test.cpp)
target_link_libraries(mavlink_signing_test PRIVATE safeland_mavlink GTest::gtest_main)
gtest_discover_tests(mavlink_signing_test DISCOVERY_TIMEOUT 60)

# The signing timestamp kept across restarts (stage_signing.hpp's keeper needs the framework's
# parameter header and nlohmann-json, as the stages that use it do).
add_executable(mavlink_signing_timestamp_test signing_timestamp_test.cpp)
target_link_libraries(mavlink_signing_timestamp_test PRIVATE safeland_mavlink safeland_framework nlohmann_json::nlohmann_json
  GTest::gmock GTest::gtest_main)
gtest_discover_tests(mavlink_signing_timestamp_test DISCOVERY_TIMEOUT 60)
