# Hostile-input tests (issue #9).  Included from tests/CMakeLists.txt.
#
#   test_hostile          allocation failure injected into every allocation of every solve
#                         setting and of a file load; nothing accepted is lost; 10^6 duplicate
#                         edges; one node / no edges / hostile information through every setting;
#                         tests/corpus/ and fuzz/corpus/ replayed through the fuzzers' harnesses
#   test_hostile_fixed_*  one library bug these tests or the fuzzers found (test_hostile
#                         --regression NAME), each fixed: the check guards the fix.  A bug found
#                         and not fixed at once gets its check registered with WILL_FAIL first.
#
# test_hostile defines malloc/calloc/realloc/free itself (fault injection), so it must not link
# the heap meter, which does the same.

vfslam_test(test_hostile test_hostile.c)
if(NOT TARGET test_hostile)
  return()
endif()
# the harness the fuzzers use, so the corpora replay through the same code
target_sources(test_hostile PRIVATE ${PROJECT_SOURCE_DIR}/fuzz/api_sequence.c)
target_include_directories(test_hostile PRIVATE ${PROJECT_SOURCE_DIR}/fuzz)
# 10^6 edges: a 1.3 GB arena and three solves; under the sanitizers a few minutes
set_tests_properties(test_hostile PROPERTIES TIMEOUT 1500 LABELS hostile)

if(CMAKE_CROSSCOMPILING)
  # under qemu-user (scripts/cross-aarch64.sh): the longest solve on 10^5 duplicates, not 10^6
  set_property(TEST test_hostile APPEND PROPERTY ENVIRONMENT "VFT_EMULATED=1")
endif()

get_test_property(test_hostile ENVIRONMENT _vfslam_hostile_env)
# Bugs these tests and the fuzzers found, all fixed: each check runs as a regression test.
foreach(_bug io_uninitialised_handle add_edge_undocumented_numerical solve_gps_fixes_on_one_node
             chi2_nan_huge_measurement oom_free_uninitialised_cholesky
             update_marks_unconnected_keyframes_solved write_graph_gps_on_node_without_pose)
  add_test(NAME test_hostile_fixed_${_bug} COMMAND test_hostile --regression ${_bug})
  set_tests_properties(test_hostile_fixed_${_bug} PROPERTIES
    ENVIRONMENT "${_vfslam_hostile_env}" TIMEOUT 900 LABELS "hostile;regression")
endforeach()
