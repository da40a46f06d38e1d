# safeland.detector.plane_fit: Auterion-like landing-zone detector with PCL RANSAC (issue 4).
# Debian 12's VTK config (pulled in by PCL) needs MPI::MPI_C: find MPI's C component first (the
# top-level project enables C). Without PCL the plugin is skipped, the rest of the tree still builds.
find_package(MPI QUIET COMPONENTS C)
find_package(PCL 1.10 QUIET COMPONENTS common sample_consensus segmentation)
if(NOT PCL_FOUND)
  message(WARNING "PCL not found: safeland.detector.plane_fit is not built")
  return()
endif()
safeland_add_plugin(NAME plane_fit SOURCES src/plane_fit.cpp LIBRARIES safeland::depth safeland::depth_gaps ${PCL_LIBRARIES})
target_include_directories(safeland_plugin_plane_fit SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
target_compile_definitions(safeland_plugin_plane_fit PRIVATE ${PCL_DEFINITIONS})
if(SAFELAND_BUILD_TESTS)
  safeland_add_plugin_test(NAME plane_fit_test SOURCES tests/plane_fit_test.cpp LIBRARIES safeland::test_scenes ${OpenCV_LIBS})
  add_dependencies(plane_fit_test safeland_plugin_plane_fit)
endif()
