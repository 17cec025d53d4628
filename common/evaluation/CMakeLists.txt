octcal_library(evaluation SOURCES variety_sweep.cc
               DEPS octcal::simulation octcal::detection octcal::registration nlohmann_json::nlohmann_json)
octcal_test(evaluation_test SOURCES variety_sweep_test.cc DEPS octcal::evaluation)
