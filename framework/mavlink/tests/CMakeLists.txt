# Codec tests.
add_executable(mavlink_test mavlink_test.cpp)
target_link_libraries(mavlink_test PRIVATE safeland_mavlink GTest::gtest_main)
gtest_discover_tests(mavlink_test DISCOVERY_TIMEOUT 60)
