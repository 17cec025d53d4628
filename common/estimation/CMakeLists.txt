# A calibration run's logic without DDS: pairing, completeness, online solves, health, state.
octcal_library(estimation SOURCES calibration_runs.cc DEPS octcal::registration nlohmann_json::nlohmann_json)
octcal_test(estimation_test SOURCES calibration_runs_test.cc DEPS octcal::estimation)
