octcal_library(estimation SOURCES drift_filter.cc drift_tracker.cc DEPS octcal::registration Eigen3::Eigen)
octcal_test(estimation_test SOURCES drift_filter_test.cc drift_tracker_test.cc
            DEPS octcal::estimation octcal::simulation)
