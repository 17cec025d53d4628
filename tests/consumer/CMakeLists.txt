# An integrator's project: uses an installed octcal through its package config only
# (tests/package_test.sh installs octcal into a prefix and builds this against it).
cmake_minimum_required(VERSION 3.22)
project(octcal_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(octcal 0.1 REQUIRED)
add_executable(consumer consumer.cc)
target_link_libraries(consumer PRIVATE octcal::detection octcal::registration octcal::simulation)
