# safeland.occupancy.octomap: OctoMap occupancy stage (PCL voxel filter + ray-cast insertion).
# OctoMap's config defines variables (OCTOMAP_INCLUDE_DIRS, OCTOMAP_LIBRARIES), not targets.
# Debian's VTK config (pulled in by PCL) needs MPI::MPI_C first. Everything is QUIET and guarded so
# that a machine without PCL or OctoMap still configures the rest of the project.
find_package(octomap QUIET)
find_package(MPI QUIET COMPONENTS C)
find_package(PCL 1.10 QUIET COMPONENTS common filters)
if(NOT octomap_FOUND OR NOT PCL_FOUND)
  message(WARNING "octomap_occupancy: OctoMap or PCL not found, safeland.occupancy.octomap is not built")
  return()
endif()

safeland_add_plugin(NAME octomap_occupancy SOURCES src/octomap_occupancy.cpp
  LIBRARIES safeland::occupancy ${OCTOMAP_LIBRARIES} ${PCL_LIBRARIES} ${OpenCV_LIBS})
target_include_directories(safeland_plugin_octomap_occupancy SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS} ${PCL_INCLUDE_DIRS})
target_compile_definitions(safeland_plugin_octomap_occupancy PRIVATE ${PCL_DEFINITIONS})
if(SAFELAND_SANITIZE)
  # Eigen stops trusting malloc's 16-byte alignment under AddressSanitizer and switches to its
  # handmade allocator, while Debian's PCL libraries (built without ASan) use plain malloc: a point
  # vector grown inside libpcl_filters would then be freed here with the wrong scheme. Keep this
  # translation unit on PCL's scheme.
  target_compile_definitions(safeland_plugin_octomap_occupancy PRIVATE EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()

if(SAFELAND_BUILD_TESTS)
  safeland_add_plugin_test(NAME octomap_occupancy_test SOURCES tests/octomap_occupancy_test.cpp
    LIBRARIES safeland::test_scenes ${OCTOMAP_LIBRARIES} ${OpenCV_LIBS})
  target_include_directories(octomap_occupancy_test SYSTEM PRIVATE ${OCTOMAP_INCLUDE_DIRS})
  add_dependencies(octomap_occupancy_test safeland_plugin_octomap_occupancy)
  # Both occupancy plugins over the simulator, swapped in the pipeline YAML. It needs the sim_scene
  # plugin (plugins/sim_scene, built by a full build; configured after this folder, so no
  # dependency is declared) and skips when it is not there.
  safeland_add_plugin_test(NAME occupancy_pipeline_test SOURCES tests/occupancy_pipeline_test.cpp)
  add_dependencies(occupancy_pipeline_test safeland_plugin_octomap_occupancy safeland_plugin_quadrant_grid)
endif()
if(SAFELAND_BUILD_BENCHMARKS)
  safeland_add_benchmark(NAME octomap_occupancy_bench SOURCES bench/octomap_occupancy_bench.cpp
    LIBRARIES safeland::test_scenes ${OpenCV_LIBS})
  if(TARGET octomap_occupancy_bench)
    add_dependencies(octomap_occupancy_bench safeland_plugin_octomap_occupancy)
  endif()
endif()
