# Debian 12 cmocka 1.1.7 has a CONFIG package with variables, not an imported target
find_package(cmocka CONFIG REQUIRED)

# vfslam_test(NAME source.c [LIBS ...]): one cmocka executable, one ctest entry.  A test whose
# part is missing exits 77 (vt_skip in support/test_support.h): ctest reports it Skipped, and
# under CI=true it fails instead.
function(vfslam_test name source)
  add_executable(${name} ${source} support/test_support.c support/bitwise.c)
  target_link_libraries(${name} PRIVATE vfslam_sim vfslam ${CMOCKA_LIBRARIES} m ${ARGN})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support ${PROJECT_SOURCE_DIR}/src ${CMOCKA_INCLUDE_DIR})
  target_compile_options(${name} PRIVATE ${VFSLAM_WARNINGS})
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77 ENVIRONMENT
    "VFSLAM_DATASETS=${PROJECT_SOURCE_DIR}/../shared/datasets;VFSLAM_SOURCE_DIR=${PROJECT_SOURCE_DIR};VFSLAM_BIN_DIR=${CMAKE_BINARY_DIR}/bin")
endfunction()

vfslam_test(test_ingest test_ingest.c)
vfslam_test(test_no_malloc test_no_malloc.c vfslam_heapmeter)
vfslam_test(test_se2 test_se2.c)
vfslam_test(test_format test_format.c)
vfslam_test(test_triangles test_triangles.c)
vfslam_test(test_scale test_scale.c)
vfslam_test(test_seed test_seed.c)
vfslam_test(test_methods test_methods.c)
vfslam_test(test_io test_io.c)
vfslam_test(test_sim test_sim.c)
vfslam_test(test_datasets test_datasets.c)
vfslam_test(test_tools test_tools.c)
vfslam_test(test_gps test_gps.c)
vfslam_test(test_stages test_stages.c)
vfslam_test(test_certify test_certify.c)
vfslam_test(test_memory test_memory.c vfslam_heapmeter)
vfslam_test(test_arena test_arena.c)

# Tests of areas with their own fragment (outliers, LCM bridge, streaming, hostile input, package,
# the Python package, threads, the firmware build).
include(${CMAKE_CURRENT_SOURCE_DIR}/outliers.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/lcm.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/streaming.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/hostile.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/package.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/python.cmake)
# Thread safety under ThreadSanitizer (not in the VFSLAM_SANITIZE build: ASan and TSan cannot mix).
include(${CMAKE_CURRENT_SOURCE_DIR}/threads.cmake)
include(${CMAKE_CURRENT_SOURCE_DIR}/firmware.cmake)

# The layers (DESIGN.md "Layers"): no file includes from a layer above its own.
add_test(NAME layers COMMAND bash ${PROJECT_SOURCE_DIR}/scripts/layers.sh)
