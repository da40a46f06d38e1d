# safeland.source.labelled: real labelled nadir images as a source with ground truth (issue 14).
safeland_add_plugin(NAME labelled SOURCES src/labelled_source.cpp LIBRARIES safeland::labels ${OpenCV_LIBS})
if(SAFELAND_BUILD_TESTS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tests/labelled_test.cpp)
  safeland_add_plugin_test(NAME labelled_test SOURCES tests/labelled_test.cpp LIBRARIES ${OpenCV_LIBS})
  target_compile_definitions(labelled_test PRIVATE SAFELAND_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(labelled_test safeland_plugin_labelled)
endif()
