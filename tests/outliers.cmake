vfslam_test(test_outliers test_outliers.c)
