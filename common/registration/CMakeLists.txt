octcal_library(registration SOURCES registration.cc DEPS Eigen3::Eigen Ceres::ceres)
octcal_test(registration_test SOURCES registration_test.cc DEPS octcal::registration)
octcal_test(third_party_agreement_test SOURCES third_party_agreement_test.cc
            DEPS octcal::registration opencv_calib3d ${PCL_LIBRARIES} SYSTEM_INCLUDES ${PCL_INCLUDE_DIRS})
