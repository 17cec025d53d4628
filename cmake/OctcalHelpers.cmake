# octcal_library(NAME SOURCES ... DEPS ...): a library octcal_NAME with alias octcal::NAME.
function(octcal_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(octcal_${name} ${ARG_SOURCES})
  add_library(octcal::${name} ALIAS octcal_${name})
  target_include_directories(octcal_${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(octcal_${name} PUBLIC ${ARG_DEPS} PRIVATE octcal_warnings)
endfunction()

# The DDS Security credentials of the tests that run DDS participants: made at test time by the
# CTest fixture octcal_credentials (tests/CMakeLists.txt), never committed.
set(OCTCAL_TEST_SECURITY_DIR "${PROJECT_BINARY_DIR}/tests/security")

# octcal_test(NAME [SECURE] SOURCES ... DEPS ... [LABELS ...]): a GoogleTest binary whose tests
# CTest discovers; SECURE ones run their participants with the fixture's credentials.
function(octcal_test name)
  if(NOT OCTCAL_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "SECURE" "" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main octcal_warnings)
  target_compile_definitions(${name} PRIVATE
    OCTCAL_SHARED_DATA_DIR="${OCTCAL_SHARED_DATA_DIR}")
  set(properties TIMEOUT 600)
  if(ARG_SECURE)
    list(APPEND properties FIXTURES_REQUIRED octcal_credentials ENVIRONMENT "OCTCAL_SECURITY_DIR=${OCTCAL_TEST_SECURITY_DIR}")
  endif()
  if(ARG_LABELS)
    list(APPEND properties LABELS "${ARG_LABELS}")
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ${properties})
endfunction()
