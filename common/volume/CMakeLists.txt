octcal_library(volume SOURCES volume.cc surface_peak.cc DEPS Eigen3::Eigen opencv_core)
octcal_test(volume_test SOURCES volume_test.cc DEPS octcal::volume)
