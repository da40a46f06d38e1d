# safeland::sdk: what a plugin links. It carries the framework library, its public headers and the
# compile flags that host and plugin must share (see docs/writing-a-plugin.md, ABI policy).
add_library(safeland_sdk INTERFACE)
add_library(safeland::sdk ALIAS safeland_sdk)
target_link_libraries(safeland_sdk INTERFACE safeland_framework ${OpenCV_LIBS})
set_target_properties(safeland_sdk PROPERTIES EXPORT_NAME sdk)
