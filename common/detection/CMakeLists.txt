octcal_library(detection SOURCES needle_detector.cc foreground.cc ellipse_fit.cc
               DEPS octcal::volume octcal::distortion Ceres::ceres opencv_imgproc
                    pcl_common pcl_filters pcl_search pcl_kdtree pcl_sample_consensus Threads::Threads)
target_include_directories(octcal_detection SYSTEM PUBLIC ${PCL_INCLUDE_DIRS})
octcal_test(detection_test SOURCES needle_detector_test.cc foreground_test.cc ellipse_fit_test.cc DEPS octcal::detection octcal::simulation octcal::io)
