octcal_library(detection SOURCES needle_detector.cc foreground.cc ellipse_fit.cc
               DEPS octcal::volume octcal::distortion Ceres::ceres opencv_imgproc ${PCL_LIBRARIES} Threads::Threads)
target_include_directories(octcal_detection SYSTEM PUBLIC ${PCL_INCLUDE_DIRS})
octcal_test(detection_test SOURCES needle_detector_test.cc foreground_test.cc ellipse_fit_test.cc DEPS octcal::detection octcal::simulation octcal::io)
