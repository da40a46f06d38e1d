# safeland.filter.terrain: zone filter from colour and texture (issue 14).
safeland_add_plugin(NAME terrain SOURCES src/terrain_filter.cpp src/terrain_cues.cpp LIBRARIES ${OpenCV_LIBS})
if(SAFELAND_BUILD_TESTS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/tests/terrain_test.cpp)
  safeland_add_plugin_test(NAME terrain_test SOURCES tests/terrain_test.cpp src/terrain_cues.cpp LIBRARIES ${OpenCV_LIBS})
  target_include_directories(terrain_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  add_dependencies(terrain_test safeland_plugin_terrain)
endif()
