# Needle tip and ball detection: the pipeline (needle_detector) over one file per stage.
octcal_library(detection
  SOURCES needle_detector.cc foreground.cc segmentation.cc section_ellipses.cc ellipse_fit.cc lattice_clusters.cc
          pcl_clusters.cc grown_segmentation.cc needle_geometry.cc footprint_fit.cc tip_locators.cc tip_plausibility.cc
          ball_locator.cc
  DEPS octcal::volume octcal::distortion Ceres::ceres opencv_imgproc
       pcl_common pcl_filters pcl_search pcl_kdtree pcl_sample_consensus Threads::Threads)
# PCL's headers only where PCL is used (pcl_clusters.cc, ball_locator.cc).
target_include_directories(octcal_detection SYSTEM PRIVATE ${PCL_INCLUDE_DIRS})
octcal_test(detection_test
  SOURCES needle_detector_test.cc foreground_test.cc segmentation_test.cc section_ellipses_test.cc ellipse_fit_test.cc
          lattice_clusters_test.cc grown_segmentation_test.cc needle_geometry_test.cc footprint_fit_test.cc
          tip_locators_test.cc tip_plausibility_test.cc ball_locator_test.cc
  DEPS octcal::detection octcal::simulation octcal::io)
# The real frames inside the repository (tests/data/hexapod, tests/real_data.h).
if(TARGET detection_test)
  target_compile_definitions(detection_test PRIVATE OCTCAL_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
endif()
