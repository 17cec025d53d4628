find_package(benchmark REQUIRED)
add_executable(octcal_bench octcal_bench.cc)
target_link_libraries(octcal_bench PRIVATE octcal::detection octcal::registration octcal::simulation
                      benchmark::benchmark octcal_warnings)
add_executable(octcal_dds_bench dds_bench.cc)
target_link_libraries(octcal_dds_bench PRIVATE octcal::service_support benchmark::benchmark octcal_warnings)
