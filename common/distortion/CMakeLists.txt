octcal_library(distortion SOURCES fan_model.cc DEPS octcal::volume Eigen3::Eigen)
octcal_test(distortion_test SOURCES fan_model_test.cc DEPS octcal::distortion)
