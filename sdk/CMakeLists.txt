# safeland::sdk: what a plugin links. It carries the framework library, its public headers and the
# compile flags that host and plugin must share (see docs/writing-a-plugin.md, ABI policy).
add_library(safeland_sdk INTERFACE)
add_library(safeland::sdk ALIAS safeland_sdk)
target_link_libraries(safeland_sdk INTERFACE safeland_framework safeland_build_flags ${OpenCV_LIBS})
set_target_properties(safeland_sdk PROPERTIES EXPORT_NAME sdk)

# ---- CMake package: find_package(safeland) after `cmake --install build --prefix P` ----------------
include(CMakePackageConfigHelpers)
set(SAFELAND_CMAKE_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/safeland)

install(TARGETS safeland_sdk safeland_build_flags EXPORT safelandTargets)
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
