vfslam_test(test_streaming test_streaming.c)
# support/fault_alloc.c replaces malloc & co. for the whole process: only the tests that make
# allocations fail link it (test_no_malloc counts with tools/heap_meter.c instead).
target_sources(test_streaming PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support/fault_alloc.c)
