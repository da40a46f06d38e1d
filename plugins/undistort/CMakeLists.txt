# safeland.filter.undistort: a lens frame to a virtual nadir pinhole (issue 18, step 3).
safeland_add_plugin(NAME undistort SOURCES src/undistort_filter.cpp LIBRARIES ${OpenCV_LIBS})
if(SAFELAND_BUILD_TESTS)
  safeland_add_plugin_test(NAME undistort_test SOURCES tests/undistort_test.cpp LIBRARIES ${OpenCV_LIBS})
  add_dependencies(undistort_test safeland_plugin_undistort safeland_plugin_sim_scene safeland_plugin_canny_plz)
endif()
