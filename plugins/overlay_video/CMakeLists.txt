# safeland.sink.overlay_video: watchable video of a run (issue 8).
safeland_add_plugin(NAME overlay_video SOURCES src/overlay_video.cpp LIBRARIES ${OpenCV_LIBS})
if(SAFELAND_BUILD_TESTS)
  safeland_add_plugin_test(NAME overlay_video_test SOURCES tests/overlay_video_test.cpp LIBRARIES ${OpenCV_LIBS})
endif()
safeland_add_benchmark(NAME overlay_video_bench SOURCES bench/overlay_video_bench.cpp LIBRARIES ${OpenCV_LIBS})
