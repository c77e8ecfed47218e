vfslam_test(test_streaming test_streaming.c)
