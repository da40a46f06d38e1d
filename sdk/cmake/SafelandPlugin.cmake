# safeland_add_plugin(NAME <name> SOURCES <files...> [LIBRARIES <targets...>] [NO_INSTALL])
#
# Builds the plugin library libsafeland_plugin_<name>.so against safeland::sdk, puts it where the
# loader looks (the build tree's lib/safeland/plugins, or SAFELAND_PLUGIN_OUTPUT_DIR if set) and
# installs it next to the framework's plugins. Works in safeland's own tree and out of tree after
# find_package(safeland).
function(safeland_add_plugin)
  cmake_parse_arguments(ARG "NO_INSTALL" "NAME" "SOURCES;LIBRARIES" ${ARGN})
  if(NOT ARG_NAME OR NOT ARG_SOURCES)
    message(FATAL_ERROR "safeland_add_plugin: NAME and SOURCES are required")
  endif()
  set(target safeland_plugin_${ARG_NAME})
  add_library(${target} MODULE ${ARG_SOURCES})
  target_link_libraries(${target} PRIVATE safeland::sdk ${ARG_LIBRARIES})
  set_target_properties(${target} PROPERTIES
    PREFIX "lib"
    OUTPUT_NAME ${target}
    CXX_VISIBILITY_PRESET hidden
    VISIBILITY_INLINES_HIDDEN ON)
  if(NOT SAFELAND_PLUGIN_OUTPUT_DIR)
    set(SAFELAND_PLUGIN_OUTPUT_DIR ${CMAKE_BINARY_DIR}/lib/safeland/plugins)
  endif()
  set_target_properties(${target} PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${SAFELAND_PLUGIN_OUTPUT_DIR})
  if(NOT SAFELAND_PLUGIN_INSTALL_DIR)
    set(SAFELAND_PLUGIN_INSTALL_DIR lib/safeland/plugins)
  endif()
  if(NOT ARG_NO_INSTALL)
    install(TARGETS ${target} LIBRARY DESTINATION ${SAFELAND_PLUGIN_INSTALL_DIR})
  endif()
endfunction()

# safeland_add_plugin_test(NAME <test> SOURCES <files...> [LIBRARIES <targets...>])
# A GoogleTest executable for a plugin; SAFELAND_PLUGIN_DIR and SAFELAND_DATA_DIR are defined.
function(safeland_add_plugin_test)
  cmake_parse_arguments(ARG "" "NAME" "SOURCES;LIBRARIES" ${ARGN})
  add_executable(${ARG_NAME} ${ARG_SOURCES})
  target_link_libraries(${ARG_NAME} PRIVATE safeland::sdk safeland::testing GTest::gtest_main ${ARG_LIBRARIES})
  gtest_discover_tests(${ARG_NAME} DISCOVERY_TIMEOUT 60
    PROPERTIES ENVIRONMENT "SAFELAND_PLUGIN_PATH=${SAFELAND_PLUGIN_OUTPUT_DIR}")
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
  add_executable(${ARG_NAME} ${ARG_SOURCES})
  target_link_libraries(${ARG_NAME} PRIVATE safeland::sdk safeland::tools ${ARG_LIBRARIES})
  install(TARGETS ${ARG_NAME} RUNTIME DESTINATION bin)
endfunction()
