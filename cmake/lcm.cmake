# The LCM bridge (issue #8): message types generated from lcm_types/*.lcm at build time, the
# daemon vfslam-lcm-bridge, and the two LCM examples (robot simulator, listener).  Included from
# the top-level CMakeLists.txt when VFSLAM_WITH_LCM=ON.  Installs nothing yet.
#
# Debian: liblcm-dev (lcm/lcm.h, -llcm), liblcm-bin (lcm-gen).  LCM ships no CMake package, so
# find it by hand; a machine without it builds everything else and says so.

find_program(LCM_GEN_EXECUTABLE lcm-gen)
find_path(LCM_INCLUDE_DIR lcm/lcm.h)
find_library(LCM_LIBRARY lcm)
if(NOT LCM_GEN_EXECUTABLE OR NOT LCM_INCLUDE_DIR OR NOT LCM_LIBRARY)
  message(WARNING "LCM not found (lcm-gen: ${LCM_GEN_EXECUTABLE}, lcm/lcm.h: ${LCM_INCLUDE_DIR}, "
                  "liblcm: ${LCM_LIBRARY}): the LCM bridge is not built. "
                  "Debian: apt-get install liblcm-dev liblcm-bin")
  return()
endif()

# libsodium (Debian libsodium-dev): HMAC-SHA-256 of the bridge's authenticated messages (--key).
# A well-kept library, never a hand-written hash; without it the bridge is not built.
find_path(SODIUM_INCLUDE_DIR sodium.h)
find_library(SODIUM_LIBRARY sodium)
if(NOT SODIUM_INCLUDE_DIR OR NOT SODIUM_LIBRARY)
  message(WARNING "libsodium not found: the LCM bridge is not built. Debian: apt-get install libsodium-dev")
  return()
endif()

# --- message types: C sources generated into the build tree ----------------------------------
set(VFSLAM_LCM_TYPES edge_t gps_t sequenced_edge_t sequenced_gps_t resend_request_t solve_request_t
    pose_array_t status_t)
set(VFSLAM_LCM_GEN_DIR ${CMAKE_BINARY_DIR}/lcm_gen/c)
set(_vfslam_lcm_files "")
set(_vfslam_lcm_sources "")
set(_vfslam_lcm_headers "")
foreach(_t IN LISTS VFSLAM_LCM_TYPES)
  list(APPEND _vfslam_lcm_files ${PROJECT_SOURCE_DIR}/lcm_types/${_t}.lcm)
  list(APPEND _vfslam_lcm_sources ${VFSLAM_LCM_GEN_DIR}/vfslam_${_t}.c)
  list(APPEND _vfslam_lcm_headers ${VFSLAM_LCM_GEN_DIR}/vfslam_${_t}.h)
endforeach()
add_custom_command(
  OUTPUT ${_vfslam_lcm_sources} ${_vfslam_lcm_headers}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${VFSLAM_LCM_GEN_DIR}
  COMMAND ${LCM_GEN_EXECUTABLE} --c --c-cpath ${VFSLAM_LCM_GEN_DIR} --c-hpath ${VFSLAM_LCM_GEN_DIR}
          ${_vfslam_lcm_files}
  DEPENDS ${_vfslam_lcm_files}
  COMMENT "lcm-gen: C code for the vfslam message types"
  VERBATIM)

add_library(vfslam_lcm_types STATIC ${_vfslam_lcm_sources})
target_include_directories(vfslam_lcm_types PUBLIC ${VFSLAM_LCM_GEN_DIR} ${LCM_INCLUDE_DIR})
target_link_libraries(vfslam_lcm_types PUBLIC ${LCM_LIBRARY})
# lcm-gen's code, for this target only: no -Wpedantic (its hash functions compare a void * with a
# function pointer) and no -Wunused-parameter (its empty decode_cleanup functions); the rest of
# VFSLAM_WARNINGS stays, errors included.  Its headers pass the full set in our own targets.
target_compile_options(vfslam_lcm_types PRIVATE -Wall -Wextra -Wno-unused-parameter -Werror)

# --- HMAC trailers (libsodium), receive-buffer URLs, and the publisher side of the delivery contract: linked by the
# daemon, the robot simulator and the listener, and by any C program that feeds the bridge
add_library(vfslam_lcm_auth STATIC bridge/auth.c bridge/lcm_url.c)
target_include_directories(vfslam_lcm_auth PUBLIC ${PROJECT_SOURCE_DIR}/bridge ${SODIUM_INCLUDE_DIR})
target_link_libraries(vfslam_lcm_auth PUBLIC ${SODIUM_LIBRARY})
target_compile_options(vfslam_lcm_auth PRIVATE ${VFSLAM_WARNINGS})

add_library(vfslam_lcm_publisher STATIC bridge/publisher.c)
target_link_libraries(vfslam_lcm_publisher PUBLIC vfslam_lcm_auth vfslam_lcm_types)
target_compile_options(vfslam_lcm_publisher PRIVATE ${VFSLAM_WARNINGS})

# --- the daemon: everything but main() is a library, so the tests drive the same handlers -----
add_library(vfslam_bridge STATIC
  bridge/options.c      # command line
  bridge/validate.c     # decode, fingerprint, finite numbers, field ranges
  bridge/keyframes.c    # keyframe rule, pending queues
  bridge/eventlog.c     # write-ahead LCM event log with a CRC32C per record, recovery, salvage
  bridge/publish.c      # pose_array_t, status_t and resend_request_t; kernel drops
  bridge/delivery.c     # exactly-once sequenced input, gaps, resend schedule
  bridge/bridge.c)      # handlers, policy, poll loop
target_include_directories(vfslam_bridge PUBLIC ${PROJECT_SOURCE_DIR}/bridge)
target_link_libraries(vfslam_bridge PUBLIC vfslam vfslam_lcm_auth vfslam_lcm_types m)
target_compile_options(vfslam_bridge PRIVATE ${VFSLAM_WARNINGS})

add_executable(vfslam-lcm-bridge bridge/main.c)
target_link_libraries(vfslam-lcm-bridge PRIVATE vfslam_bridge)
target_compile_options(vfslam-lcm-bridge PRIVATE ${VFSLAM_WARNINGS})

# --- examples (LCM ones live here, not in examples/examples.cmake) ---------------------------
add_executable(vfslam-robot-sim examples/robot_sim.c)
target_link_libraries(vfslam-robot-sim PRIVATE vfslam_sim vfslam vfslam_lcm_publisher m)
target_compile_options(vfslam-robot-sim PRIVATE ${VFSLAM_WARNINGS})

add_executable(vfslam-listener examples/listener.c)
target_link_libraries(vfslam-listener PRIVATE vfslam_lcm_publisher vfslam_lcm_auth vfslam_lcm_types m)
target_compile_options(vfslam-listener PRIVATE ${VFSLAM_WARNINGS})
