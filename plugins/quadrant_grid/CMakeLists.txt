# safeland.occupancy.quadrant_grid: the paper's depth-quadrant descent guidance.
safeland_add_plugin(NAME quadrant_grid SOURCES src/quadrant_grid.cpp LIBRARIES safeland::occupancy ${OpenCV_LIBS})
if(SAFELAND_BUILD_TESTS)
  safeland_add_plugin_test(NAME quadrant_grid_test SOURCES tests/quadrant_grid_test.cpp
    LIBRARIES safeland::test_scenes ${OpenCV_LIBS})
  add_dependencies(quadrant_grid_test safeland_plugin_quadrant_grid)
endif()
if(SAFELAND_BUILD_BENCHMARKS)
  safeland_add_benchmark(NAME quadrant_grid_bench SOURCES bench/quadrant_grid_bench.cpp LIBRARIES safeland::test_scenes ${OpenCV_LIBS})
  if(TARGET quadrant_grid_bench)
    add_dependencies(quadrant_grid_bench safeland_plugin_quadrant_grid)
  endif()
endif()
