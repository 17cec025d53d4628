octcal_library(registration SOURCES registration.cc DEPS Eigen3::Eigen Ceres::ceres)
octcal_test(registration_test SOURCES registration_test.cc DEPS octcal::registration)
