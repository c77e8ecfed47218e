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
# test_hostile links support/fault_alloc.c, which defines malloc/calloc/realloc/free (fault
# injection), so it must not link the heap meter, which does the same.

vfslam_test(test_hostile test_hostile.c)
if(NOT TARGET test_hostile)
  return()
endif()
target_sources(test_hostile PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support/fault_alloc.c)
# the harness the fuzzers use, so the corpora replay through the same code
target_sources(test_hostile PRIVATE ${PROJECT_SOURCE_DIR}/fuzz/api_sequence.c)
target_include_directories(test_hostile PRIVATE ${PROJECT_SOURCE_DIR}/fuzz)
# 10^6 edges: a 1.3 GB arena and three solves; under the sanitizers a few minutes
set_tests_properties(test_hostile PROPERTIES TIMEOUT 1500 LABELS hostile)

if(CMAKE_CROSSCOMPILING)
  # under qemu-user (scripts/cross-aarch64.sh): the longest solve on 10^5 duplicates, not 10^6
  set_property(TEST test_hostile APPEND PROPERTY ENVIRONMENT "VFT_EMULATED=1")
endif()

# Bugs these tests and the fuzzers found, all fixed: each check runs as a regression test,
# test_hostile_fixed_NAME, one for each name `test_hostile --list` prints (discovered when ctest
# starts, as hostile_regressions.cmake.in says).
get_test_property(test_hostile ENVIRONMENT _hostile_env)
set(_hostile_emulator "")
if(CMAKE_CROSSCOMPILING_EMULATOR)
  list(JOIN CMAKE_CROSSCOMPILING_EMULATOR "\" \"" _hostile_emulator)
  set(_hostile_emulator "\"${_hostile_emulator}\"")
endif()
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/hostile_regressions.cmake.in
               ${CMAKE_CURRENT_BINARY_DIR}/hostile_regressions.cmake.gen @ONLY)
file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/hostile_regressions.cmake
     INPUT ${CMAKE_CURRENT_BINARY_DIR}/hostile_regressions.cmake.gen)
set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES ${CMAKE_CURRENT_BINARY_DIR}/hostile_regressions.cmake)
