# safeland.source.sim_scene: scene simulator with exact ground truth (issue 3).
# The scenario: its YAML readers, the file's schema, trajectories, the random scene generator.
set(SIM_SCENE_SCENARIO_SOURCES src/scenario.cpp src/scenario_yaml.cpp src/trajectories.cpp src/random_scenario.cpp)
safeland_add_plugin(NAME sim_scene
  SOURCES src/sim_scene_plugin.cpp ${SIM_SCENE_SCENARIO_SOURCES} src/renderer.cpp
  LIBRARIES ${OpenCV_LIBS} yaml-cpp)
# The per-pixel loops (ground resampling, depth noise) need the vectoriser; RelWithDebInfo is -O2.
set_source_files_properties(src/renderer.cpp src/sim_scene_plugin.cpp PROPERTIES COMPILE_OPTIONS "-O3")
if(SAFELAND_BUILD_TESTS)
  safeland_add_plugin_test(NAME sim_scene_test SOURCES tests/sim_scene_test.cpp LIBRARIES ${OpenCV_LIBS})
  target_compile_definitions(sim_scene_test PRIVATE SAFELAND_SIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  # The renderer linked in directly, to count the work a mosaic build does (road-marking dashes).
  safeland_add_plugin_test(NAME sim_scene_mosaic_test SOURCES tests/mosaic_test.cpp ${SIM_SCENE_SCENARIO_SOURCES} src/renderer.cpp
    LIBRARIES ${OpenCV_LIBS} yaml-cpp)
endif()
safeland_add_benchmark(NAME sim_scene_bench SOURCES bench/sim_scene_bench.cpp LIBRARIES ${OpenCV_LIBS})
safeland_add_fuzzer(NAME scenario_fuzz
  SOURCES fuzz/scenario_fuzz.cpp ${SIM_SCENE_SCENARIO_SOURCES} src/renderer.cpp
  LIBRARIES ${OpenCV_LIBS} yaml-cpp
  CORPUS "${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus:${PROJECT_SOURCE_DIR}/configs/scenarios"
  DICT ${PROJECT_BINARY_DIR}/fuzz/scenario.dict)
