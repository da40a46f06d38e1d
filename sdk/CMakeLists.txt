# safeland::sdk: what a plugin links. It carries the framework library, its public headers and the
# compile flags that host and plugin must share (see docs/writing-a-plugin.md, ABI policy).
add_library(safeland_sdk INTERFACE)
add_library(safeland::sdk ALIAS safeland_sdk)
target_link_libraries(safeland_sdk INTERFACE safeland_framework safeland_build_flags ${OpenCV_LIBS})
set_target_properties(safeland_sdk PROPERTIES EXPORT_NAME sdk)

# Named libraries plugins share (header-only), so that no plugin includes another plugin's folder:
# safeland::occupancy, the input checks and descent guidance both occupancy stages use;
# safeland::test_scenes, exact synthetic depth scenes and checks for depth-stage tests and benchmarks, and
# the zone detectors' exact nadir scenes (zone_scene.hpp);
# safeland::depth_gaps, the gaps of missing depth wide enough to hide an obstacle (the depth detectors).
# safeland::depth, what every depth consumer needs: valid samples, the one depth size rule and its
# checks, the depth image's pinhole, back-projection, medians of valid samples (safeland/depth.hpp).
add_library(safeland_depth INTERFACE)
add_library(safeland::depth ALIAS safeland_depth)
target_include_directories(safeland_depth INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/depth/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(safeland_depth INTERFACE safeland_sdk)
set_target_properties(safeland_depth PROPERTIES EXPORT_NAME depth)
add_library(safeland_occupancy INTERFACE)
add_library(safeland::occupancy ALIAS safeland_occupancy)
target_include_directories(safeland_occupancy INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/occupancy/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(safeland_occupancy INTERFACE safeland_sdk safeland_depth)
set_target_properties(safeland_occupancy PROPERTIES EXPORT_NAME occupancy)
add_library(safeland_test_scenes INTERFACE)
add_library(safeland::test_scenes ALIAS safeland_test_scenes)
target_include_directories(safeland_test_scenes INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/test_scenes/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(safeland_test_scenes INTERFACE safeland_sdk)
set_target_properties(safeland_test_scenes PROPERTIES EXPORT_NAME test_scenes)
# safeland::telemetry, the vehicle's state at a time from MAVLink telemetry (interpolation, height
# above ground, NED to ground): the live source and `safeland tlog-to-csv` share it.
add_library(safeland_telemetry INTERFACE)
add_library(safeland::telemetry ALIAS safeland_telemetry)
target_include_directories(safeland_telemetry INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/telemetry/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(safeland_telemetry INTERFACE safeland_sdk safeland_mavlink)
set_target_properties(safeland_telemetry PROPERTIES EXPORT_NAME telemetry)
# safeland::study, shards, resume and the settings file of the evaluation tools (header-only).
add_library(safeland_study INTERFACE)
add_library(safeland::study ALIAS safeland_study)
target_include_directories(safeland_study INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/study/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(safeland_study INTERFACE safeland_sdk fmt::fmt)
set_target_properties(safeland_study PROPERTIES EXPORT_NAME study)
add_library(safeland_depth_gaps INTERFACE)
add_library(safeland::depth_gaps ALIAS safeland_depth_gaps)
target_include_directories(safeland_depth_gaps INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/depth_gaps/include> $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(safeland_depth_gaps INTERFACE safeland_sdk)
set_target_properties(safeland_depth_gaps PROPERTIES EXPORT_NAME depth_gaps)
# safeland::labels, class tables and per-pixel classes of labelled real images (the labelled source,
# `safeland detect --labels`). Build tree only (not installed: it would add yaml-cpp to the package).
add_library(safeland_labels INTERFACE)
add_library(safeland::labels ALIAS safeland_labels)
target_include_directories(safeland_labels INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/labels/include)
target_link_libraries(safeland_labels INTERFACE safeland_sdk yaml-cpp fmt::fmt)
install(DIRECTORY depth/include/safeland occupancy/include/safeland test_scenes/include/safeland telemetry/include/safeland depth_gaps/include/safeland
  study/include/safeland
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})

# ---- CMake package: find_package(safeland) after `cmake --install build --prefix P` ----------------
include(CMakePackageConfigHelpers)
set(SAFELAND_CMAKE_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/safeland)

install(TARGETS safeland_sdk safeland_build_flags safeland_depth safeland_occupancy safeland_test_scenes safeland_telemetry safeland_depth_gaps safeland_study EXPORT safelandTargets)
install(EXPORT safelandTargets NAMESPACE safeland:: DESTINATION ${SAFELAND_CMAKE_INSTALL_DIR}
  FILE safelandTargets.cmake)

# The config re-finds every package whose targets appear in the exported link interfaces:
# OpenCV (safeland::sdk links the components safeland was built with, the framework opencv_core),
# nlohmann_json (framework, public json.hpp), fmt (safeland::testing is static and uses it),
# CLI11 and spdlog (safeland::tools, only needed by safeland_add_tool).
set(SAFELAND_OPENCV_COMPONENTS "")
foreach(lib ${OpenCV_LIBS})
  string(REGEX REPLACE "^opencv_" "" component "${lib}")
  list(APPEND SAFELAND_OPENCV_COMPONENTS ${component})
endforeach()
string(REPLACE ";" " " SAFELAND_OPENCV_COMPONENTS "${SAFELAND_OPENCV_COMPONENTS}")
set(SAFELAND_SANITIZE_CONFIG ${SAFELAND_SANITIZE})
configure_package_config_file(cmake/safelandConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/safelandConfig.cmake
  INSTALL_DESTINATION ${SAFELAND_CMAKE_INSTALL_DIR}
  PATH_VARS SAFELAND_PLUGIN_INSTALL_DIR CMAKE_INSTALL_BINDIR)
# 0.x: a new minor version may change the plugin ABI (kAbiVersion), so only the same minor matches.
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/safelandConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES
  ${CMAKE_CURRENT_BINARY_DIR}/safelandConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/safelandConfigVersion.cmake
  cmake/SafelandPlugin.cmake
  DESTINATION ${SAFELAND_CMAKE_INSTALL_DIR})
