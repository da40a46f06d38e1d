# safeland.source.sim_scene: scene simulator with exact ground truth (issue 3).
safeland_add_plugin(NAME sim_scene
  SOURCES src/sim_scene_plugin.cpp
  LIBRARIES ${OpenCV_LIBS} yaml-cpp)
target_compile_definitions(safeland_plugin_sim_scene PRIVATE
  SAFELAND_SIM_DATA_DIR_DEFAULT="${SAFELAND_DATA_DIR_DEFAULT}")
