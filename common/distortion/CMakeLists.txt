octcal_library(distortion SOURCES fan_model.cc slide_calibration.cc
               DEPS octcal::volume Eigen3::Eigen Ceres::ceres)
octcal_test(distortion_test SOURCES fan_model_test.cc DEPS octcal::distortion)
octcal_test(slide_calibration_test SOURCES slide_calibration_test.cc
            DEPS octcal::distortion octcal::simulation)
