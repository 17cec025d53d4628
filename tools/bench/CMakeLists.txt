find_package(benchmark REQUIRED)
find_package(zstd REQUIRED)
add_executable(octcal_bench octcal_bench.cc)
target_link_libraries(octcal_bench PRIVATE octcal::detection octcal::registration octcal::simulation
                      benchmark::benchmark zstd::libzstd_shared octcal_warnings)
add_executable(octcal_dds_bench dds_bench.cc)
target_link_libraries(octcal_dds_bench PRIVATE octcal::dds benchmark::benchmark octcal_warnings)
add_executable(octcal_net_bench net_bench.cc)
target_link_libraries(octcal_net_bench PRIVATE octcal::dds CLI11::CLI11 nlohmann_json::nlohmann_json octcal_warnings)
