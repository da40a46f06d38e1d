# safeland.filter.motion_depth: depth from the drone's own motion (issue 14).
safeland_add_plugin(NAME motion_depth SOURCES src/motion_depth_filter.cpp src/parallax.cpp
                    LIBRARIES safeland::depth ${OpenCV_LIBS} spdlog::spdlog fmt::fmt)
if(SAFELAND_BUILD_TESTS)
  # parallax.cpp compiled in too: its median is tested directly.
  safeland_add_plugin_test(NAME motion_depth_test SOURCES tests/motion_depth_test.cpp src/parallax.cpp LIBRARIES ${OpenCV_LIBS} fmt::fmt)
  target_include_directories(motion_depth_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  target_compile_definitions(motion_depth_test PRIVATE SAFELAND_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_dependencies(motion_depth_test safeland_plugin_motion_depth safeland_plugin_sim_scene)
endif()
if(SAFELAND_BUILD_BENCHMARKS)
  safeland_add_benchmark(NAME motion_depth_bench SOURCES bench/motion_depth_bench.cpp LIBRARIES ${OpenCV_LIBS})
  if(TARGET motion_depth_bench)
    target_include_directories(motion_depth_bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/tests)
    add_dependencies(motion_depth_bench safeland_plugin_motion_depth)
  endif()
  # Digests of the depth frames on fixed inputs, to compare two builds bit for bit (README.md).
  safeland_add_benchmark(NAME motion_depth_digest SOURCES bench/motion_depth_digest.cpp LIBRARIES ${OpenCV_LIBS} fmt::fmt spdlog::spdlog)
  if(TARGET motion_depth_digest)
    target_include_directories(motion_depth_digest PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/tests)
    target_compile_definitions(motion_depth_digest PRIVATE SAFELAND_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
    add_dependencies(motion_depth_digest safeland_plugin_motion_depth safeland_plugin_sim_scene)
  endif()
endif()
