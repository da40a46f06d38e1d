cmake_minimum_required(VERSION 3.25)
# C is enabled because Debian's VTK config (pulled in by PCL) needs MPI::MPI_C.
project(safeland VERSION 0.8.1 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(SAFELAND_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SAFELAND_BUILD_TESTS "Build the tests" ON)
option(SAFELAND_BUILD_BENCHMARKS "Build the Google Benchmark targets" ON)
# libFuzzer targets (clang only; scripts/setup.sh --fuzz builds them into build-fuzz/, see docs/reliability.md).
# Every target is compiled with ASan + UBSan and libFuzzer's coverage; the fuzzers link libFuzzer.
option(SAFELAND_FUZZ "Build the libFuzzer targets with ASan + UBSan (needs clang)" OFF)
if(SAFELAND_FUZZ AND NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "SAFELAND_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_C_COMPILER=clang")
endif()

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_C_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
  set(CMAKE_CXX_COMPILER_LAUNCHER "${CCACHE_PROGRAM}")
endif()

include(GNUInstallDirs)
# Build tree mirrors the install tree, so the loader finds plugins the same way in both:
# <prefix>/lib/libsafeland_framework.so and <prefix>/lib/safeland/plugins/libsafeland_plugin_*.so
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
set(SAFELAND_PLUGIN_OUTPUT_DIR ${PROJECT_BINARY_DIR}/lib/safeland/plugins)
set(SAFELAND_PLUGIN_INSTALL_DIR ${CMAKE_INSTALL_LIBDIR}/safeland/plugins)
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs videoio video features2d calib3d)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(yaml-cpp REQUIRED)
find_package(Boost 1.74 REQUIRED COMPONENTS filesystem)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
# The framework decodes JPEG and PNG itself (framework/src/image_io.cpp), with EXIF from libexif.
find_package(JPEG REQUIRED)
find_package(PNG REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBEXIF REQUIRED IMPORTED_TARGET libexif)
if(SAFELAND_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  include(GoogleTest)
endif()
if(SAFELAND_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
endif()

# Flags every safeland target (and every out-of-tree plugin, through safeland::sdk) shares.
# Exported as safeland::build_flags (see sdk/CMakeLists.txt): the C++ standard, the libstdc++ string
# ABI and the sanitizer flags go to out-of-tree plugins too; the warnings are for safeland's own code.
add_library(safeland_build_flags INTERFACE)
set_target_properties(safeland_build_flags PROPERTIES EXPORT_NAME build_flags)
target_compile_features(safeland_build_flags INTERFACE cxx_std_17)
target_compile_options(safeland_build_flags INTERFACE $<BUILD_INTERFACE:-Wall> $<BUILD_INTERFACE:-Wextra>)
# The libstdc++ dual ABI (std::string, std::list layout) must match across the plugin boundary. In
# tree every target is compiled alike; an installed safeland pins its value for plugins.
include(CheckCXXSourceCompiles)
check_cxx_source_compiles("#include <string>
#if !defined(_GLIBCXX_USE_CXX11_ABI) || _GLIBCXX_USE_CXX11_ABI != 1
#error not the new ABI
#endif
int main() { return 0; }" SAFELAND_GLIBCXX_CXX11_ABI_1)
check_cxx_source_compiles("#include <string>
#if !defined(_GLIBCXX_USE_CXX11_ABI) || _GLIBCXX_USE_CXX11_ABI != 0
#error not the old ABI
#endif
int main() { return 0; }" SAFELAND_GLIBCXX_CXX11_ABI_0)
if(SAFELAND_GLIBCXX_CXX11_ABI_1)
  target_compile_definitions(safeland_build_flags INTERFACE $<INSTALL_INTERFACE:_GLIBCXX_USE_CXX11_ABI=1>)
elseif(SAFELAND_GLIBCXX_CXX11_ABI_0)
  target_compile_definitions(safeland_build_flags INTERFACE $<INSTALL_INTERFACE:_GLIBCXX_USE_CXX11_ABI=0>)
endif()
if(SAFELAND_SANITIZE)
  target_compile_options(safeland_build_flags INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(safeland_build_flags INTERFACE -fsanitize=address,undefined)
endif()
if(SAFELAND_FUZZ)
  # fuzzer-no-link: coverage instrumentation everywhere; only the fuzz executables link libFuzzer's main.
  target_compile_options(safeland_build_flags INTERFACE -fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(safeland_build_flags INTERFACE -fsanitize=address,undefined)
endif()

# Test data recorded by others lives outside the repository (see README, "Real data").
set(SAFELAND_DATA_DIR_DEFAULT "${PROJECT_SOURCE_DIR}/../shared/data")

add_subdirectory(framework)
add_subdirectory(framework/mavlink)
include(sdk/cmake/SafelandPlugin.cmake)
add_subdirectory(sdk)

# Every folder under plugins/ with a CMakeLists.txt is one plugin (or a small family of them).
file(GLOB SAFELAND_PLUGIN_DIRS LIST_DIRECTORIES true ${PROJECT_SOURCE_DIR}/plugins/*)
list(SORT SAFELAND_PLUGIN_DIRS)
set(SAFELAND_ONLY_PLUGINS "" CACHE STRING "Build only these plugin folders (semicolon list); empty = all")
foreach(plugin_dir ${SAFELAND_PLUGIN_DIRS})
  get_filename_component(plugin_name ${plugin_dir} NAME)
  if(SAFELAND_ONLY_PLUGINS AND NOT plugin_name IN_LIST SAFELAND_ONLY_PLUGINS)
    continue()
  endif()
  if(EXISTS ${plugin_dir}/CMakeLists.txt)
    add_subdirectory(${plugin_dir})
  endif()
endforeach()

add_subdirectory(eval)

if(SAFELAND_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(SAFELAND_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
if(SAFELAND_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
