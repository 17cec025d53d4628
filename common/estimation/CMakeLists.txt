# Estimation without DDS: a calibration run's pairing, completeness, online solves, health and
# state; the drift filter and tracker that follow the calibration over hours.
octcal_library(estimation SOURCES calibration_runs.cc drift_filter.cc drift_tracker.cc
               DEPS octcal::registration Eigen3::Eigen nlohmann_json::nlohmann_json)
octcal_test(estimation_test SOURCES calibration_runs_test.cc drift_filter_test.cc drift_tracker_test.cc
            DEPS octcal::estimation octcal::simulation)
