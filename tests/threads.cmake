# threads_tsan: tests/test_threads.c (two handles solving on two threads at once, bit for bit the
# single-threaded results) built with the library's own sources under ThreadSanitizer, so that a
# race anywhere in the library fails it.  One executable: VFSLAM_SOURCES (the top CMakeLists.txt)
# and the simulator, compiled again with -fsanitize=thread -g -O1; CXSparse and GeographicLib stay
# Debian's uninstrumented builds (neither keeps shared state across calls).  gcc's runtime is
# libtsan (libgcc-12-dev, pulled in by build-essential), clang's is in libclang-rt-dev.
#
# Not in the sanitizer build (VFSLAM_SANITIZE: ASan and TSan cannot share a process): there the
# test does not exist rather than being skipped, so CI=true holds in both builds.
if(VFSLAM_SANITIZE)
  return()
endif()

include(CheckCSourceCompiles)
set(CMAKE_REQUIRED_FLAGS "-fsanitize=thread")
set(CMAKE_REQUIRED_LINK_OPTIONS "-fsanitize=thread")
check_c_source_compiles("int main(void) { return 0; }" VFSLAM_HAVE_TSAN)
unset(CMAKE_REQUIRED_FLAGS)
unset(CMAKE_REQUIRED_LINK_OPTIONS)
if(NOT VFSLAM_HAVE_TSAN)
  # a missing runtime is a missing part: Skipped, or a failure under CI=true (support/skip.sh)
  add_test(NAME threads_tsan COMMAND bash -c
    "source '${CMAKE_CURRENT_SOURCE_DIR}/support/skip.sh'; skip_test 'the compiler cannot link -fsanitize=thread'")
  set_tests_properties(threads_tsan PROPERTIES SKIP_RETURN_CODE 77)
  return()
endif()

find_package(Threads REQUIRED)
set(vfslam_tsan_sources ${VFSLAM_SOURCES} src/sim/sim.c)
list(TRANSFORM vfslam_tsan_sources PREPEND ${PROJECT_SOURCE_DIR}/)
add_executable(test_threads_tsan ${CMAKE_CURRENT_SOURCE_DIR}/test_threads.c
  ${CMAKE_CURRENT_SOURCE_DIR}/support/bitwise.c ${vfslam_tsan_sources})
target_include_directories(test_threads_tsan PRIVATE ${PROJECT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR}/src
  ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_compile_options(test_threads_tsan PRIVATE -fsanitize=thread -g -O1 $<$<COMPILE_LANGUAGE:C>:${VFSLAM_WARNINGS}>)
target_link_options(test_threads_tsan PRIVATE -fsanitize=thread)
target_link_libraries(test_threads_tsan PRIVATE vfslam_cxsparse m Threads::Threads)
if(VFSLAM_WITH_GEOGRAPHICLIB)
  target_include_directories(test_threads_tsan PRIVATE ${GeographicLib_INCLUDE_DIRS})
  target_link_libraries(test_threads_tsan PRIVATE ${GeographicLib_LIBRARIES})
  target_compile_definitions(test_threads_tsan PRIVATE VFSLAM_HAVE_GEOGRAPHICLIB=1)
endif()
set_target_properties(test_threads_tsan PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
add_test(NAME threads_tsan COMMAND test_threads_tsan)
set_tests_properties(threads_tsan PROPERTIES ENVIRONMENT "TSAN_OPTIONS=halt_on_error=1:second_deadlock_stack=1")
