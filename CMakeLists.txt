cmake_minimum_required(VERSION 3.22)
project(octcal VERSION 0.1.0 LANGUAGES C CXX)

# Marker-free OCT hand-eye calibration. See README.md and docs/design.md.

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(OCTCAL_BUILD_TESTS "Build the test suite" ON)
option(OCTCAL_WERROR "Treat warnings as errors" OFF)
set(OCTCAL_SANITIZER "" CACHE STRING "Instrument everything: address (AddressSanitizer with UndefinedBehaviorSanitizer) or thread")
set_property(CACHE OCTCAL_SANITIZER PROPERTY STRINGS "" address thread)
if(OCTCAL_SANITIZER STREQUAL "address")
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
elseif(OCTCAL_SANITIZER STREQUAL "thread")
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
elseif(NOT OCTCAL_SANITIZER STREQUAL "")
  message(FATAL_ERROR "OCTCAL_SANITIZER=${OCTCAL_SANITIZER}: use address, thread or nothing")
endif()

# libFuzzer targets (fuzz/, docs/fuzzing.md): clang only; every library gets coverage
# instrumentation and ASan + UBSan, the fuzzers link libFuzzer's main.
option(OCTCAL_FUZZ "Build the libFuzzer targets in fuzz/ (needs clang)" OFF)
if(OCTCAL_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "OCTCAL_FUZZ needs clang (CC=clang CXX=clang++), not ${CMAKE_CXX_COMPILER_ID}")
  endif()
  if(NOT OCTCAL_SANITIZER STREQUAL "")
    message(FATAL_ERROR "OCTCAL_FUZZ brings its own sanitizers: leave OCTCAL_SANITIZER empty")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

# Warnings for our own targets only (third-party headers are included as SYSTEM).
add_library(octcal_warnings INTERFACE)
target_compile_options(octcal_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
                       -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Wunused
                       -Woverloaded-virtual -Wformat=2)
if(OCTCAL_WERROR)
  target_compile_options(octcal_warnings INTERFACE -Werror)
endif()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(spdlog REQUIRED)
find_package(Ceres REQUIRED)
find_package(ZLIB REQUIRED)
# Debian's TeemConfig.cmake exports a library path from its build tree; find Teem directly.
find_path(TEEM_INCLUDE_DIR teem/nrrd.h REQUIRED)
find_library(TEEM_LIBRARY teem REQUIRED)
add_library(Teem::teem UNKNOWN IMPORTED)
set_target_properties(Teem::teem PROPERTIES IMPORTED_LOCATION "${TEEM_LIBRARY}"
                      INTERFACE_INCLUDE_DIRECTORIES "${TEEM_INCLUDE_DIR}")
find_package(Threads REQUIRED)
find_package(fastcdr REQUIRED)
find_package(fastrtps 2.9 REQUIRED)
# Debian's PCL config loads VTK, whose exported targets need MPI::MPI_C to exist.
find_package(MPI REQUIRED COMPONENTS C)
find_package(PCL 1.13 REQUIRED COMPONENTS common io filters search kdtree segmentation registration
             sample_consensus)

include(cmake/OctcalHelpers.cmake)

if(OCTCAL_BUILD_TESTS OR OCTCAL_FUZZ)
  enable_testing()
endif()
if(OCTCAL_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

# Where the real fixtures live (../shared/data beside the checkout).
set(OCTCAL_SHARED_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH
    "Folder with the real OCT datasets (shared/data)")

add_subdirectory(idl)
add_subdirectory(common)
add_subdirectory(services)
add_subdirectory(tools)
if(OCTCAL_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(OCTCAL_FUZZ)
  add_subdirectory(fuzz)
endif()

# Installation: the services and the command line (bin/), the algorithm libraries of common/
# with their headers and an exported package (find_package(octcal): octcal::registration, …),
# the IDL and the deployment files the programs find at run time (share/octcal/).
install(DIRECTORY common/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/octcal/common
        FILES_MATCHING PATTERN "*.h" PATTERN "*_test*" EXCLUDE PATTERN "test_*" EXCLUDE)
install(FILES idl/octcal.idl DESTINATION ${CMAKE_INSTALL_DATADIR}/octcal/idl)
install(FILES deploy/fastdds_profiles.xml DESTINATION ${CMAKE_INSTALL_DATADIR}/octcal/deploy)
install(PROGRAMS deploy/run-pipeline.sh deploy/tune-host.sh DESTINATION ${CMAKE_INSTALL_DATADIR}/octcal/deploy)
install(EXPORT octcalTargets NAMESPACE octcal:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/octcal)
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/octcalConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/octcalConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/octcal
                              PATH_VARS CMAKE_INSTALL_DATADIR)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/octcalConfigVersion.cmake
                                 COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/octcalConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/octcalConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/octcal)
