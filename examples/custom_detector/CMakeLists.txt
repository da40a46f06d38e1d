# An example safeland plugin built out of tree, against an installed safeland:
#   cmake -S examples/custom_detector -B build-example -DCMAKE_PREFIX_PATH=<safeland prefix>
#   cmake --build build-example && ctest --test-dir build-example
#   cmake --install build-example --prefix <safeland prefix>   # then `safeland plugins` lists it
cmake_minimum_required(VERSION 3.20)
project(safeland_custom_detector VERSION 0.6.0 LANGUAGES CXX)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

# Gives safeland::sdk (framework + the flags this plugin must share with the host),
# safeland::testing and safeland_add_plugin() / safeland_add_plugin_test().
find_package(safeland 0.8 REQUIRED)

safeland_add_plugin(NAME texture_zones SOURCES src/texture_zones.cpp LIBRARIES opencv_imgproc)
target_compile_options(safeland_plugin_texture_zones PRIVATE -Wall -Wextra)

option(BUILD_TESTING "Build the tests" ON)
if(BUILD_TESTING)
  enable_testing()
  safeland_add_plugin_test(NAME texture_zones_test SOURCES tests/texture_zones_test.cpp LIBRARIES opencv_imgproc)
  target_compile_options(texture_zones_test PRIVATE -Wall -Wextra)
  add_dependencies(texture_zones_test safeland_plugin_texture_zones)
endif()
