# safeland_mavlink: a MAVLink 2 (and 1) codec written from the published message definitions.
# Standard library, POSIX (the link: sockets, termios, a thread) and OpenSSL's SHA-256 (message
# signing, linked privately), so any plugin (or tool) can link it; see README.md.
find_package(Threads REQUIRED)
find_package(OpenSSL REQUIRED COMPONENTS Crypto)
add_library(safeland_mavlink SHARED
  src/crc.cpp
  src/messages.cpp
  src/codec.cpp
  src/link.cpp
  src/signing.cpp
  src/timesync.cpp)
add_library(safeland::mavlink ALIAS safeland_mavlink)
target_include_directories(safeland_mavlink PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(safeland_mavlink PUBLIC safeland_build_flags Threads::Threads PRIVATE OpenSSL::Crypto)
set_target_properties(safeland_mavlink PROPERTIES
  VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR}
  EXPORT_NAME mavlink)

# Installed for plugin authors with the framework (export set and package: sdk/CMakeLists.txt).
install(DIRECTORY include/safeland DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS safeland_mavlink EXPORT safelandTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

# In-tree test support for the node-mavlink peer (tests/mavlink_peer): safeland/mavlink/node_peer.hpp.
add_library(safeland_mavlink_node_peer INTERFACE)
add_library(safeland::mavlink_node_peer ALIAS safeland_mavlink_node_peer)
target_include_directories(safeland_mavlink_node_peer INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/testing/include)
target_compile_definitions(safeland_mavlink_node_peer INTERFACE SAFELAND_MAVLINK_PEER_DIR="${PROJECT_SOURCE_DIR}/tests/mavlink_peer")

if(SAFELAND_BUILD_TESTS)
  add_subdirectory(tests)
endif()
