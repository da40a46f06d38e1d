safeland_add_plugin(NAME replay SOURCES src/replay_source.cpp LIBRARIES opencv_imgcodecs opencv_videoio fmt::fmt)
if(SAFELAND_BUILD_TESTS)
  safeland_add_plugin_test(NAME replay_test SOURCES tests/replay_test.cpp LIBRARIES opencv_imgcodecs opencv_videoio opencv_imgproc)
endif()
