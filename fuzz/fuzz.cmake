# libFuzzer targets (issue #9), included from the top-level CMakeLists.txt.  Built only with clang
# and -DVFSLAM_FUZZ=ON; scripts/fuzz.sh configures build-fuzz that way (with VFSLAM_SANITIZE=ON,
# so every target, the library included, also runs under ASan + UBSan) and runs each target.
#
#   fuzz_g2o_reader     the g2o / TORO reader: scan, load into a non-empty handle, roll-back,
#                       solve, write, reload
#   fuzz_api_sequence   add / solve / update / set_config / read-back / load / init in any order
#                       with hostile numbers, on a small arena, invariants after every call
#   fuzz_lcm_bridge     the LCM bridge's decode + validate + apply path (vfb_bridge_input), when
#                       the bridge is built (VFSLAM_WITH_LCM and LCM found)
#
# The decoders live in fuzz/api_sequence.c, which tests/test_hostile.c also compiles to replay
# tests/corpus/ and fuzz/corpus/ in the ordinary test suite.

option(VFSLAM_FUZZ "Build the libFuzzer targets (clang only)" OFF)

if(VFSLAM_FUZZ)
  if(NOT CMAKE_C_COMPILER_ID STREQUAL "Clang")
    message(WARNING "VFSLAM_FUZZ needs clang (CC=clang); compiler is ${CMAKE_C_COMPILER_ID}: "
                    "no fuzz targets")
  else()
    if(NOT VFSLAM_SANITIZE)
      message(STATUS "fuzz targets without ASan/UBSan: configure with -DVFSLAM_SANITIZE=ON to add them")
    endif()
    # coverage instrumentation for the code under test; only the fuzz executables link libFuzzer
    foreach(_t vfslam vfslam_bridge vfslam_lcm_types)
      if(TARGET ${_t})
        target_compile_options(${_t} PRIVATE -fsanitize=fuzzer-no-link)
      endif()
    endforeach()

    set(_vfz_dir ${CMAKE_CURRENT_LIST_DIR})
    function(vfslam_fuzz_target name)
      add_executable(${name} ${_vfz_dir}/${name}.c ${_vfz_dir}/fuzz_common.c ${ARGN})
      target_include_directories(${name} PRIVATE ${_vfz_dir} ${PROJECT_SOURCE_DIR}/tests/support)
      target_compile_options(${name} PRIVATE ${VFSLAM_WARNINGS} -fsanitize=fuzzer-no-link)
      target_link_options(${name} PRIVATE -fsanitize=fuzzer)
      set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/fuzz)
    endfunction()

    # the harness's bit-exact comparisons are the tests' (tests/support/bitwise.c)
    vfslam_fuzz_target(fuzz_g2o_reader ${_vfz_dir}/api_sequence.c ${PROJECT_SOURCE_DIR}/tests/support/bitwise.c)
    target_link_libraries(fuzz_g2o_reader PRIVATE vfslam)
    vfslam_fuzz_target(fuzz_api_sequence ${_vfz_dir}/api_sequence.c ${PROJECT_SOURCE_DIR}/tests/support/bitwise.c)
    target_link_libraries(fuzz_api_sequence PRIVATE vfslam)

    if(TARGET vfslam_bridge)
      vfslam_fuzz_target(fuzz_lcm_bridge)
      target_link_libraries(fuzz_lcm_bridge PRIVATE vfslam_bridge)
    else()
      message(STATUS "fuzz_lcm_bridge not built: no vfslam_bridge target (VFSLAM_WITH_LCM=OFF or LCM missing)")
    endif()
  endif()
endif()
