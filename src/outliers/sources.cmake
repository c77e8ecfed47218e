# §6 outlier removal: the files beyond cycle.c and status.c (listed in the top-level CMakeLists).
target_sources(vfslam PRIVATE
  ${CMAKE_CURRENT_LIST_DIR}/paths.c
  ${CMAKE_CURRENT_LIST_DIR}/connect.c
  ${CMAKE_CURRENT_LIST_DIR}/recheck.c)

# bench/outliers.sh: scores §6 on simulated cities from the C API (the simulator's g2o output does
# not say which edges are false)
add_executable(vfslam-outlier-bench ${PROJECT_SOURCE_DIR}/bench/outliers_bench.c)
target_link_libraries(vfslam-outlier-bench PRIVATE vfslam_sim m)
target_compile_options(vfslam-outlier-bench PRIVATE ${VFSLAM_WARNINGS})
