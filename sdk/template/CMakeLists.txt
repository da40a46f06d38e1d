# A starter safeland plugin. Copy this folder, rename `my_detector` (folder, NAME below, the type id
# in src/my_detector.cpp), and build it against an installed safeland:
#   cmake -S . -B build -DCMAKE_PREFIX_PATH=<safeland prefix>
#   cmake --build build && ctest --test-dir build
#   cmake --install build --prefix <safeland prefix>     # `safeland plugins` now lists it
cmake_minimum_required(VERSION 3.20)
project(my_safeland_plugin VERSION 0.6.0 LANGUAGES CXX)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

# safeland::sdk (framework + the compile flags the plugin must share with the host),
# safeland::testing (StageHarness), safeland_add_plugin(), safeland_add_plugin_test().
find_package(safeland 0.8 REQUIRED)

# Builds lib/safeland/plugins/libsafeland_plugin_my_detector.so; installs to lib/safeland/plugins.
safeland_add_plugin(NAME my_detector SOURCES src/my_detector.cpp)
target_compile_options(safeland_plugin_my_detector PRIVATE -Wall -Wextra)

option(BUILD_TESTING "Build the tests" ON)
if(BUILD_TESTING)
  enable_testing()
  # Runs with SAFELAND_PLUGIN_PATH = this build's plugin folder.
  safeland_add_plugin_test(NAME my_detector_test SOURCES tests/my_detector_test.cpp)
  add_dependencies(my_detector_test safeland_plugin_my_detector)
endif()
