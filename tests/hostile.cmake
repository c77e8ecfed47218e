# Hostile-input tests (issue #9).  Included from tests/CMakeLists.txt.
#
#   test_hostile          allocation failure injected into every allocation of every solve
#                         setting and of a file load; nothing accepted is lost; 10^6 duplicate
#                         edges; one node / no edges / hostile information through every setting;
#                         tests/corpus/ and fuzz/corpus/ replayed through the fuzzers' harnesses
#   test_hostile_bug_*    one known library bug each (test_hostile --known-bug NAME).  WILL_FAIL:
#                         green while the bug is there, red the day it is fixed; then delete
#                         WILL_FAIL here and the matching KNOWN BUG step-around in
#                         fuzz/api_sequence.c, and the entry guards the fix.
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
# Bugs these tests found and that are fixed: they now run as ordinary regression tests.
foreach(_bug io_uninitialised_handle add_edge_undocumented_numerical solve_gps_fixes_on_one_node
             chi2_nan_huge_measurement oom_free_uninitialised_cholesky
             update_marks_unconnected_keyframes_solved)
  add_test(NAME test_hostile_fixed_${_bug} COMMAND test_hostile --known-bug ${_bug})
  set_tests_properties(test_hostile_fixed_${_bug} PROPERTIES
    ENVIRONMENT "${_vfslam_hostile_env}" TIMEOUT 900 LABELS "hostile;regression")
endforeach()
# Bugs still open: each test reproduces its bug (WILL_FAIL), so it turns red the day it is fixed.
foreach(_bug write_graph_gps_on_node_without_pose small_arena_scratch oom_absorbed_by_second_start)
  add_test(NAME test_hostile_bug_${_bug} COMMAND test_hostile --known-bug ${_bug})
  set_tests_properties(test_hostile_bug_${_bug} PROPERTIES
    ENVIRONMENT "${_vfslam_hostile_env}" WILL_FAIL TRUE TIMEOUT 900 LABELS "hostile;known_bug")
endforeach()
