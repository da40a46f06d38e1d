# safeland.tracker.motion: ego-motion compensated moving-object tracker (issue 5).
# The algorithm lives in a small static library so that the plugin, its tests, the benchmark and
# the evaluation tool all run the same code.
# One file per job (README.md, "Code layout"); MotionTrackerCore runs a frame through them.
set(MOTION_TRACKER_PIXEL_SOURCES src/motion_tracker_core.cpp src/work_image.cpp src/lens.cpp src/ego_motion.cpp
  src/change_detection.cpp src/blob_measurement.cpp src/association.cpp src/pixel_kernels.cpp)
add_library(safeland_motion_tracker_core STATIC ${MOTION_TRACKER_PIXEL_SOURCES} src/hungarian.cpp)
target_include_directories(safeland_motion_tracker_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(safeland_motion_tracker_core PUBLIC safeland::sdk ${OpenCV_LIBS} Eigen3::Eigen)
set_target_properties(safeland_motion_tracker_core PROPERTIES CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
# The per-pixel code gains from -O3 (-O2 keeps the vectoriser to its cheapest model); the two row
# kernels of the change detection are written with OpenCV's universal intrinsics (pixel_kernels.cpp).
if(NOT CMAKE_BUILD_TYPE STREQUAL "Debug")
  set_source_files_properties(${MOTION_TRACKER_PIXEL_SOURCES} PROPERTIES COMPILE_OPTIONS "-O3")
endif()

# Planar scene renderer used by tests, benchmark and evaluation (never part of the plugin).
add_library(safeland_motion_tracker_synth STATIC src/synthetic_scene.cpp)
target_include_directories(safeland_motion_tracker_synth PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(safeland_motion_tracker_synth PUBLIC safeland::sdk ${OpenCV_LIBS})

safeland_add_plugin(NAME motion_tracker SOURCES src/motion_tracker_plugin.cpp LIBRARIES safeland_motion_tracker_core)

if(SAFELAND_BUILD_TESTS)
  safeland_add_plugin_test(NAME motion_tracker_test SOURCES tests/motion_tracker_test.cpp
    LIBRARIES safeland_motion_tracker_core safeland_motion_tracker_synth)
  add_dependencies(motion_tracker_test safeland_plugin_motion_tracker)
  # Issue 18: speed far off axis through a lens, on the simulator (with and without the undistort filter).
  safeland_add_plugin_test(NAME motion_tracker_lens_test SOURCES tests/motion_tracker_lens_test.cpp)
  add_dependencies(motion_tracker_lens_test safeland_plugin_motion_tracker safeland_plugin_sim_scene safeland_plugin_undistort)
  # Issue 18 step 4: two walkers side by side get a track each with split_people; a car stays one.
  safeland_add_plugin_test(NAME motion_tracker_crowd_test SOURCES tests/motion_tracker_crowd_test.cpp)
  add_dependencies(motion_tracker_crowd_test safeland_plugin_motion_tracker safeland_plugin_sim_scene)
endif()

safeland_add_benchmark(NAME motion_tracker_bench SOURCES bench/motion_tracker_bench.cpp
  LIBRARIES safeland_motion_tracker_core safeland_motion_tracker_synth)
