# safeland.testing.*: fault-injection stages for tests only (README.md). Built only with the tests,
# into their own folder (lib/safeland/testing_plugins), never installed: no user pipeline,
# `safeland plugins` or the contract suite finds them unless a test names that folder.
if(SAFELAND_BUILD_TESTS)
  set(SAFELAND_TESTING_FAULTS_DIR ${PROJECT_BINARY_DIR}/lib/safeland/testing_plugins)
  block()
    set(SAFELAND_PLUGIN_OUTPUT_DIR ${SAFELAND_TESTING_FAULTS_DIR})
    safeland_add_plugin(NAME testing_faults SOURCES src/testing_faults.cpp LIBRARIES ${OpenCV_LIBS} NO_INSTALL)
  endblock()
  # Real pipelines (YAML, loader, runner) with the decision plugins against every fault.
  safeland_add_plugin_test(NAME testing_faults_test SOURCES tests/testing_faults_test.cpp)
  target_compile_definitions(testing_faults_test PRIVATE SAFELAND_TESTING_FAULTS_DIR="${SAFELAND_TESTING_FAULTS_DIR}")
  add_dependencies(testing_faults_test safeland_plugin_testing_faults)
  foreach(used safeland_plugin_decision safeland_plugin_jsonl_sink)  # the decision rules; the watchdog tests' output files
    if(TARGET ${used})
      add_dependencies(testing_faults_test ${used})
    endif()
  endforeach()
endif()
