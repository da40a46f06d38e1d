# The evaluation wing: tools that score the plugins against ground truth (`safeland compare`,
# `eval-mission`, `eval`, `eval-zones`, `eval-tracker`) and their tests. They run plugins through
# the framework like any user; none is part of a plugin. compare and mission are always built (they
# load whatever plugins a pipeline names at run time); zones and tracker are skipped when the plugin
# they borrow from is not built (SAFELAND_ONLY_PLUGINS).
add_subdirectory(compare)
add_subdirectory(mission)
if(TARGET safeland_plugin_canny_plz)
  add_subdirectory(zones)
endif()
if(TARGET safeland_motion_tracker_core)
  add_subdirectory(tracker)
endif()
