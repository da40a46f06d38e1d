# `safeland eval-zones`: Table I of the paper and the zone accuracy on exact synthetic scenes and the
# ODM photos (docs/zone-accuracy.md).
safeland_add_tool(NAME safeland-eval-zones SOURCES eval_zones.cpp LIBRARIES safeland::testing safeland::study safeland::test_scenes ${OpenCV_LIBS})
add_dependencies(safeland-eval-zones safeland_plugin_canny_plz)
