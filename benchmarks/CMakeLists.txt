if(SAFELAND_BUILD_TESTS)
  safeland_add_benchmark(NAME framework_bench SOURCES framework_bench.cpp)
  target_compile_definitions(framework_bench PRIVATE SAFELAND_TEST_PLUGIN_DIR="${PROJECT_BINARY_DIR}/tests/plugins"
                                                     SAFELAND_BUILTIN_PLUGIN_DIR="${SAFELAND_PLUGIN_OUTPUT_DIR}")
  add_dependencies(framework_bench safeland_plugin_test_stages)
endif()

# The paper's pipelines with 1 and 2 graph threads (docs/architecture.md, "Parallel execution").
safeland_add_benchmark(NAME pipeline_threads_bench SOURCES pipeline_threads_bench.cpp LIBRARIES yaml-cpp)
if(TARGET pipeline_threads_bench)
  target_compile_definitions(pipeline_threads_bench PRIVATE SAFELAND_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  foreach(p IN ITEMS sim_scene canny_plz terrain motion_tracker quadrant_grid decision)
    if(TARGET safeland_plugin_${p})
      add_dependencies(pipeline_threads_bench safeland_plugin_${p})
    endif()
  endforeach()
endif()
