# `safeland eval-tracker`: Table II, the DUT composite, crowds and PETS 2009 (docs/tracker-accuracy.md).
# It runs the tracker through the plugin loader and borrows its assignment solver and planar scene
# renderer (plugins/motion_tracker's static libraries).
safeland_add_tool(NAME safeland-eval-tracker SOURCES eval_tracker.cpp
  LIBRARIES safeland_motion_tracker_core safeland_motion_tracker_synth safeland::study)
target_compile_definitions(safeland-eval-tracker PRIVATE SAFELAND_TRACKER_REPO_DIR="${PROJECT_SOURCE_DIR}")
