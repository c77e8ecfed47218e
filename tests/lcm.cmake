# Tests of the LCM bridge (issue #8).  Included from tests/CMakeLists.txt; when cmake/lcm.cmake
# did not find LCM, one test that reports the bridge not built (Skipped).
#
#   test_lcm_types      message contract: constants, C round trips, fingerprints, memq
#   test_lcm_validate   malformed messages named with the right status code; random bytes
#   test_lcm_bridge     handlers over memq://: keyframe rule, pending queues, refusals, policies
#   test_lcm_recover    SIGKILL at any point + --recover; every damage case of the CRC32C log
#                       (tails cut, mid-file refused or salvaged); counters rebuilt; file://
#   test_lcm_delivery   sequenced input: duplicates, gaps, resend, the publisher library,
#                       heartbeat, pending-queue jams and horizon, solve coalescing, HMAC
#   lcm_e2e_namespace   daemon + robot sim + listener over udpm:// in a private network
#                       namespace; final poses = batch vfslam-solve of the same graph
#   lcm_kill_recover    the daemon SIGKILLed mid-stream, restarted with --recover: same poses
#                       as an uninterrupted run; SIGTERM/SIGINT stop it cleanly
#   lcm_python_client   the Python lcm package (PyPI) as a second client: round trips both
#                       ways, hostile messages, a solve answered to Python
#   lcm_python_publisher_unit  bridge/python/vfslam_lcm_publisher.py alone over memq:// (no
#                       bridge, no namespace): seqs, resends, drops, heartbeat, MACs, key files
#   lcm_python_publisher  that library against the bridge with --key: a lossy city with
#                       duplicates taken exactly once, poses = batch solve, signed outputs
#                       verified, forged and replayed ones rejected
#   lcm_bridge_corpus   fuzz/corpus/fuzz_lcm_bridge/ through the libFuzzer target itself
#                       (lcm/fuzz_replay.c calls its entry points; no libFuzzer needed)
# The namespace tests need `unshare -n` (root, or user namespaces); without it they exit 77 and
# ctest reports them skipped.
if(NOT TARGET vfslam_bridge)
  # not built: one test says so, Skipped (a failure under CI=true, where every part must be there)
  add_test(NAME lcm_bridge_not_built
    COMMAND bash -c "echo 'SKIP: LCM was not found or VFSLAM_WITH_LCM=OFF: the bridge and its tests are not built'; [ \"\$CI\" = true ] && exit 1; exit 77")
  set_tests_properties(lcm_bridge_not_built PROPERTIES SKIP_RETURN_CODE 77)
  return()
endif()

foreach(_t types validate bridge recover delivery)
  vfslam_test(test_lcm_${_t} test_lcm_${_t}.c vfslam_bridge vfslam_lcm_publisher)
  if(TARGET test_lcm_${_t})
    target_include_directories(test_lcm_${_t} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/lcm)
  endif()
endforeach()

# Each damage case of the event log (issue #19) is also a ctest entry of its own,
# lcm_log_<case>: test_lcm_recover with VT_TEST_ONLY naming the one cmocka test.
if(TARGET test_lcm_recover)
  foreach(_case
      100_bytes_of_garbage_appended_are_cut 512_bytes_of_garbage_appended_are_cut
      4096_bytes_of_garbage_appended_are_cut 512_zero_bytes_appended_are_cut
      4096_zero_bytes_appended_are_cut 1_stray_byte_then_restart_twice
      2_stray_bytes_then_restart_twice 3_stray_bytes_then_restart_twice
      torn_last_record_is_cut changed_byte_in_the_last_edge_is_cut
      damage_mid_file_needs_salvage changed_byte_mid_file_needs_salvage
      many_damaged_records_are_counted existing_old_format_or_foreign_logs_are_refused
      unwritable_log_drops_the_input disk_full_episode_then_recover)
    add_test(NAME lcm_log_${_case} COMMAND test_lcm_recover)
    set_tests_properties(lcm_log_${_case} PROPERTIES
      ENVIRONMENT "VT_TEST_ONLY=test_${_case}" SKIP_RETURN_CODE 77)
  endforeach()
endif()

add_executable(lcm_fuzz_replay lcm/fuzz_replay.c ${PROJECT_SOURCE_DIR}/fuzz/fuzz_lcm_bridge.c)
target_link_libraries(lcm_fuzz_replay PRIVATE vfslam_bridge)
target_include_directories(lcm_fuzz_replay PRIVATE ${PROJECT_SOURCE_DIR}/fuzz)
target_compile_options(lcm_fuzz_replay PRIVATE ${VFSLAM_WARNINGS})
set_target_properties(lcm_fuzz_replay PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
add_test(NAME lcm_bridge_corpus
  COMMAND lcm_fuzz_replay ${PROJECT_SOURCE_DIR}/fuzz/corpus/fuzz_lcm_bridge)

set(_lcm_work ${CMAKE_BINARY_DIR}/tests/lcm-work)
# shell tests run as lcm/NAME.sh; Python ones as lcm/python_run.sh NAME netns|memq (NAME.py)
foreach(_t e2e_namespace kill_recover python_client:netns python_publisher_unit:memq
           python_publisher:netns)
  string(REPLACE ":" ";" _parts "${_t}")
  list(GET _parts 0 _t)
  list(LENGTH _parts _n)
  if(_n EQUAL 2)
    list(GET _parts 1 _where)
    set(_command bash ${CMAKE_CURRENT_SOURCE_DIR}/lcm/python_run.sh ${_t} ${_where})
  else()
    set(_command bash ${CMAKE_CURRENT_SOURCE_DIR}/lcm/${_t}.sh)
  endif()
  add_test(NAME lcm_${_t} COMMAND ${_command} ${CMAKE_BINARY_DIR}/bin ${_lcm_work}/${_t})
  set_tests_properties(lcm_${_t} PROPERTIES
    SKIP_RETURN_CODE 77
    TIMEOUT 600
    ENVIRONMENT "LCM_GEN=${LCM_GEN_EXECUTABLE};VFSLAM_BUILD_DIR=${CMAKE_BINARY_DIR};VFSLAM_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endforeach()
