# CMake helpers for safeland plugins. Used by safeland's own tree (included from the top-level
# CMakeLists.txt) and out of tree (included by safelandConfig.cmake after find_package(safeland)).
# See docs/writing-a-plugin.md.
#
# Variables (all optional):
#   SAFELAND_PLUGIN_OUTPUT_DIR   where plugin libraries are built (default <build>/lib/safeland/plugins)
#   SAFELAND_PLUGIN_INSTALL_DIR  where they are installed, relative to the prefix
#                                (default <libdir>/safeland/plugins, next to libsafeland_framework.so)

# Where plugins of this build go: the build tree mirrors the install tree so that the loader finds
# them the same way (<libdir>/safeland/plugins next to the framework library, or SAFELAND_PLUGIN_PATH).
function(_safeland_plugin_dirs out_build out_install)
  if(SAFELAND_PLUGIN_OUTPUT_DIR)
    set(${out_build} ${SAFELAND_PLUGIN_OUTPUT_DIR} PARENT_SCOPE)
  else()
    set(${out_build} ${CMAKE_BINARY_DIR}/lib/safeland/plugins PARENT_SCOPE)
  endif()
  if(SAFELAND_PLUGIN_INSTALL_DIR)
    set(${out_install} ${SAFELAND_PLUGIN_INSTALL_DIR} PARENT_SCOPE)
  elseif(CMAKE_INSTALL_LIBDIR)
    set(${out_install} ${CMAKE_INSTALL_LIBDIR}/safeland/plugins PARENT_SCOPE)
  else()
    set(${out_install} lib/safeland/plugins PARENT_SCOPE)
  endif()
endfunction()

# True when building against an installed safeland (imported targets) rather than in its own tree.
function(_safeland_is_out_of_tree out)
  set(result FALSE)
  if(TARGET safeland::framework)
    get_target_property(imported safeland::framework IMPORTED)
    if(imported)
      set(result TRUE)
    endif()
  endif()
  set(${out} ${result} PARENT_SCOPE)
endfunction()

# safeland_add_plugin(NAME <name> SOURCES <files...> [LIBRARIES <targets...>] [NO_INSTALL])
#
# Builds the plugin library libsafeland_plugin_<name>.so against safeland::sdk, puts it where the
# loader looks (the build tree's lib/safeland/plugins, or SAFELAND_PLUGIN_OUTPUT_DIR if set) and
# installs it next to the framework's plugins. After each link it runs safeland-manifest on the
# library, which writes libsafeland_plugin_<name>.so.manifest.json beside it (the library's own
# descriptors, ports and parameter schemas included, and its ABI stamp); the loader reads manifests
# to open only the libraries of the stages a load constructs, and refuses a library without one. Works in safeland's own tree
# and out of tree after find_package(safeland).
# (NO_MANIFEST is for safeland's own tests of the loader: a library the loader must refuse.)
function(safeland_add_plugin)
  cmake_parse_arguments(ARG "NO_INSTALL;NO_MANIFEST" "NAME" "SOURCES;LIBRARIES" ${ARGN})
  if(NOT ARG_NAME OR NOT ARG_SOURCES)
    message(FATAL_ERROR "safeland_add_plugin: NAME and SOURCES are required")
  endif()
  set(target safeland_plugin_${ARG_NAME})
  add_library(${target} MODULE ${ARG_SOURCES})
  target_link_libraries(${target} PRIVATE safeland::sdk ${ARG_LIBRARIES})
  _safeland_plugin_dirs(output_dir install_dir)
  # Hidden visibility: only the SAFELAND_PLUGIN exports are visible, so two plugins never bind each
  # other's internal symbols. The installed plugin finds libsafeland_framework.so two levels up.
  set_target_properties(${target} PROPERTIES
    PREFIX "lib"
    OUTPUT_NAME ${target}
    CXX_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON
    LIBRARY_OUTPUT_DIRECTORY ${output_dir}
    INSTALL_RPATH "$ORIGIN/../..")
  _safeland_is_out_of_tree(out_of_tree)
  if(out_of_tree)
    # Also the installed safeland's library folder, when this project installs elsewhere.
    set_target_properties(${target} PROPERTIES INSTALL_RPATH_USE_LINK_PATH ON)
  endif()
  if(NOT ARG_NO_MANIFEST)
    if(TARGET safeland_manifest)  # in safeland's own tree
      set(manifest_tool safeland_manifest)
      add_dependencies(${target} safeland_manifest)
    elseif(TARGET safeland::manifest)  # an installed safeland
      set(manifest_tool safeland::manifest)
    else()
      message(FATAL_ERROR "safeland_add_plugin(${ARG_NAME}): this safeland has no safeland-manifest tool "
                          "(safeland::manifest); install a safeland that writes plugin manifests")
    endif()
    # The tool opens the library, as the host would; a sanitizer build's leak check would fail the build.
    set(manifest_env)
    if(SAFELAND_SANITIZE OR SAFELAND_FUZZ)
      set(manifest_env ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=0)
    endif()
    add_custom_command(TARGET ${target} POST_BUILD
      COMMAND ${manifest_env} $<TARGET_FILE:${manifest_tool}> $<TARGET_FILE:${target}>
      COMMENT "Writing the plugin manifest of ${target}"
      VERBATIM)
  endif()
  if(NOT ARG_NO_INSTALL)
    install(TARGETS ${target} LIBRARY DESTINATION ${install_dir})
    if(NOT ARG_NO_MANIFEST)
      install(FILES $<TARGET_FILE:${target}>.manifest.json DESTINATION ${install_dir})
    endif()
    # Every installable plugin of this build, e.g. for a test that runs over all of them.
    set_property(GLOBAL APPEND PROPERTY SAFELAND_PLUGIN_TARGETS ${target})
  endif()
endfunction()

# safeland_add_plugin_test(NAME <test> SOURCES <files...> [LIBRARIES <targets...>])
# A GoogleTest executable for a plugin, linked with safeland::testing (StageHarness) and
# GTest::gtest_main. Its tests run with SAFELAND_PLUGIN_PATH set to this build's plugin folder, so
# StageHarness finds the plugins of this build first, then the installed ones.
function(safeland_add_plugin_test)
  cmake_parse_arguments(ARG "" "NAME" "SOURCES;LIBRARIES" ${ARGN})
  if(NOT TARGET GTest::gtest_main)
    find_package(GTest REQUIRED)
  endif()
  if(NOT COMMAND gtest_discover_tests)
    include(GoogleTest)
  endif()
  _safeland_plugin_dirs(output_dir install_dir)
  add_executable(${ARG_NAME} ${ARG_SOURCES})
  target_link_libraries(${ARG_NAME} PRIVATE safeland::sdk safeland::testing GTest::gtest_main ${ARG_LIBRARIES})
  gtest_discover_tests(${ARG_NAME} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "SAFELAND_PLUGIN_PATH=${output_dir}")
endfunction()

# safeland_add_benchmark(NAME <bench> SOURCES <files...> [LIBRARIES <targets...>])
# A Google Benchmark executable in bin/; run it by hand or through scripts/bench.sh.
function(safeland_add_benchmark)
  cmake_parse_arguments(ARG "" "NAME" "SOURCES;LIBRARIES" ${ARGN})
  if(NOT TARGET benchmark::benchmark)
    return()
  endif()
  add_executable(${ARG_NAME} ${ARG_SOURCES})
  target_link_libraries(${ARG_NAME} PRIVATE safeland::sdk safeland::testing benchmark::benchmark ${ARG_LIBRARIES})
endfunction()

# safeland_add_tool(NAME <safeland-xyz> SOURCES <files...> [LIBRARIES <targets...>])
# An executable `safeland-<cmd>` in bin/; `safeland <cmd> ...` runs it (git-style subcommands),
# so plugin families can add evaluation commands without touching the CLI.
function(safeland_add_tool)
  cmake_parse_arguments(ARG "" "NAME" "SOURCES;LIBRARIES" ${ARGN})
  if(NOT TARGET safeland::tools OR NOT TARGET CLI11::CLI11 OR NOT TARGET spdlog::spdlog)
    message(FATAL_ERROR "safeland_add_tool(${ARG_NAME}): safeland::tools needs CLI11 and spdlog "
                        "(install them so that find_package(CLI11) and find_package(spdlog) succeed)")
  endif()
  add_executable(${ARG_NAME} ${ARG_SOURCES})
  target_link_libraries(${ARG_NAME} PRIVATE safeland::sdk safeland::tools ${ARG_LIBRARIES})
  if(CMAKE_INSTALL_BINDIR)
    set(bin_dir ${CMAKE_INSTALL_BINDIR})
  else()
    set(bin_dir bin)
  endif()
  _safeland_is_out_of_tree(out_of_tree)
  if(out_of_tree)
    set_target_properties(${ARG_NAME} PROPERTIES INSTALL_RPATH_USE_LINK_PATH ON)
  endif()
  install(TARGETS ${ARG_NAME} RUNTIME DESTINATION ${bin_dir})
endfunction()

# safeland_add_fuzzer(NAME <target> SOURCES <files...> [LIBRARIES <targets...>] CORPUS <dir> [DICT <file>])
# A libFuzzer target (LLVMFuzzerTestOneInput) in bin/, built only with -DSAFELAND_FUZZ=ON (clang,
# scripts/setup.sh --fuzz). CORPUS is the folder of committed seed inputs, DICT an optional libFuzzer
# dictionary (either may be a generated file). Each target is listed in <build>/fuzz-targets.txt
# ("name binary corpus dict" per line) for scripts/fuzz.sh and the CI's short runs.
function(safeland_add_fuzzer)
  if(NOT SAFELAND_FUZZ)
    return()
  endif()
  cmake_parse_arguments(ARG "" "NAME;CORPUS;DICT" "SOURCES;LIBRARIES" ${ARGN})
  if(NOT ARG_NAME OR NOT ARG_SOURCES OR NOT ARG_CORPUS)
    message(FATAL_ERROR "safeland_add_fuzzer: NAME, SOURCES and CORPUS are required")
  endif()
  add_executable(${ARG_NAME} ${ARG_SOURCES})
  target_link_libraries(${ARG_NAME} PRIVATE safeland::sdk ${ARG_LIBRARIES})
  target_link_options(${ARG_NAME} PRIVATE -fsanitize=fuzzer)
  set(dict "-")
  if(ARG_DICT)
    set(dict ${ARG_DICT})
  endif()
  set_property(GLOBAL APPEND PROPERTY SAFELAND_FUZZ_TARGET_LINES
    "${ARG_NAME} $<TARGET_FILE:${ARG_NAME}> ${ARG_CORPUS} ${dict}")
  set_property(GLOBAL APPEND PROPERTY SAFELAND_FUZZ_TARGETS ${ARG_NAME})
endfunction()
