# The framework library: value types, stage interfaces, plugin loader, pipeline graph and runner.
# It knows no particular plugin.
add_library(safeland_framework SHARED
  src/core_types.cpp
  src/camera_model.cpp
  src/params.cpp
  src/config_error.cpp
  src/plugin_loader.cpp
  src/pipeline_config.cpp
  src/pipeline.cpp
  src/runner.cpp
  src/json.cpp
  src/input_checks.cpp
  src/data_dir.cpp
  src/input_files.cpp
  src/image_io.cpp)
add_library(safeland::framework ALIAS safeland_framework)
target_include_directories(safeland_framework PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_definitions(safeland_framework PRIVATE BOOST_DLL_USE_STD_FS
  SAFELAND_DEFAULT_DATA_DIR="${SAFELAND_DATA_DIR_DEFAULT}")
target_link_libraries(safeland_framework
  PUBLIC opencv_core nlohmann_json::nlohmann_json safeland_build_flags
  PRIVATE opencv_calib3d yaml-cpp fmt::fmt spdlog::spdlog Boost::headers Boost::filesystem ${CMAKE_DL_LIBS}
    JPEG::JPEG PNG::PNG PkgConfig::LIBEXIF)
set_target_properties(safeland_framework PROPERTIES
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
  EXPORT_NAME framework)

# OpenCV's imgcodecs behind a C interface, opened by image_io.cpp on first use from the framework
# library's own folder: formats other than JPEG and PNG, and writing images and video.
add_library(safeland_opencv_codecs MODULE codecs/opencv_codecs.cpp)
target_link_libraries(safeland_opencv_codecs PRIVATE opencv_imgcodecs opencv_videoio safeland_build_flags)
set_target_properties(safeland_opencv_codecs PROPERTIES PREFIX "lib" CXX_VISIBILITY_PRESET hidden)
add_dependencies(safeland_framework safeland_opencv_codecs)
install(TARGETS safeland_opencv_codecs LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR})

# Test support for plugin authors: the single-stage harness and the data folder helper.
add_library(safeland_testing STATIC src/stage_harness.cpp)
add_library(safeland::testing ALIAS safeland_testing)
target_link_libraries(safeland_testing PUBLIC safeland_framework PRIVATE fmt::fmt)
set_target_properties(safeland_testing PROPERTIES EXPORT_NAME testing)

# What tools (the CLI, evaluation commands) link.
add_library(safeland_tools INTERFACE)
add_library(safeland::tools ALIAS safeland_tools)
target_link_libraries(safeland_tools INTERFACE safeland_framework safeland_testing CLI11::CLI11 spdlog::spdlog fmt::fmt)
set_target_properties(safeland_tools PROPERTIES EXPORT_NAME tools)

# Installed for plugin authors: the public headers, the framework library, the harness and the
# tools' link interface. The export set and the CMake package are made in sdk/CMakeLists.txt.
install(DIRECTORY include/safeland DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS safeland_framework safeland_testing safeland_tools EXPORT safelandTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# Writes a plugin library's manifest (safeland_add_plugin runs it after each link; see
# docs/writing-a-plugin.md). Exported as safeland::manifest for out-of-tree plugins.
add_executable(safeland_manifest cli/manifest.cpp)
add_executable(safeland::manifest ALIAS safeland_manifest)
target_link_libraries(safeland_manifest PRIVATE safeland_framework)
set_target_properties(safeland_manifest PROPERTIES OUTPUT_NAME safeland-manifest EXPORT_NAME manifest)
install(TARGETS safeland_manifest EXPORT safelandTargets RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

add_executable(safeland cli/main.cpp)
# No OpenCV codec: images go through image_io.hpp (Debian's linker drops unused libraries, --as-needed).
target_link_libraries(safeland PRIVATE safeland_tools safeland_labels)
install(TARGETS safeland RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
