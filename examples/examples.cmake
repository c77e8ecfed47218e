# Examples of the public API (included from the top-level CMakeLists.txt).

# vfslam-stream: replay a g2o file keyframe by keyframe through the streaming API
# (vfslam_add_* + vfslam_update), latency percentiles, final poses with -o.  The heap meter
# measures each solve's heap peak (CSparse).
add_executable(vfslam-stream ${PROJECT_SOURCE_DIR}/examples/stream.c)
target_link_libraries(vfslam-stream PRIVATE vfslam vfslam_heapmeter m)
target_compile_options(vfslam-stream PRIVATE ${VFSLAM_WARNINGS})
set_target_properties(vfslam-stream PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
