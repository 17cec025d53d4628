include(GNUInstallDirs)

# octcal_library(NAME SOURCES ... DEPS ...): a library octcal_NAME with alias octcal::NAME.
# The libraries of common/ are the installed C++ API (exported as octcal::NAME with their
# headers under include/octcal/); the services' and tools' libraries stay inside the build.
function(octcal_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(octcal_${name} ${ARG_SOURCES})
  add_library(octcal::${name} ALIAS octcal_${name})
  target_include_directories(octcal_${name} PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
                             $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/octcal>)
  target_link_libraries(octcal_${name} PUBLIC ${ARG_DEPS} PRIVATE $<BUILD_INTERFACE:octcal_warnings>)
  file(RELATIVE_PATH folder ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_SOURCE_DIR})
  if(folder MATCHES "^common/")
    set_target_properties(octcal_${name} PROPERTIES EXPORT_NAME ${name})
    install(TARGETS octcal_${name} EXPORT octcalTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
  endif()
endfunction()

# The DDS Security credentials of the tests that run DDS participants: made at test time by the
# CTest fixture octcal_credentials (tests/CMakeLists.txt), never committed.
set(OCTCAL_TEST_SECURITY_DIR "${PROJECT_BINARY_DIR}/tests/security")

# octcal_test(NAME [SECURE] SOURCES ... DEPS ... [LABELS ...] [SYSTEM_INCLUDES ...]): a GoogleTest
# binary whose tests CTest discovers; SECURE ones run their participants with the fixture's
# credentials. Nothing is made when OCTCAL_BUILD_TESTS is off (the fuzz build).
function(octcal_test name)
  if(NOT OCTCAL_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "SECURE" "" "SOURCES;DEPS;LABELS;SYSTEM_INCLUDES" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  if(ARG_SYSTEM_INCLUDES)
    target_include_directories(${name} SYSTEM PRIVATE ${ARG_SYSTEM_INCLUDES})
  endif()
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main octcal_warnings)
  target_compile_definitions(${name} PRIVATE
    OCTCAL_SHARED_DATA_DIR="${OCTCAL_SHARED_DATA_DIR}")
  set(properties TIMEOUT 600)
  if(ARG_SECURE)
    list(APPEND properties FIXTURES_REQUIRED octcal_credentials ENVIRONMENT "OCTCAL_SECURITY_DIR=${OCTCAL_TEST_SECURITY_DIR}")
    # Label "dds": its participants authenticate each other (tools/run-tests.sh gives a failed
    # one a second run, docs/known-issues.md).
    list(APPEND ARG_LABELS dds)
  endif()
  if(ARG_LABELS)
    list(APPEND properties LABELS "${ARG_LABELS}")
  endif()
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES ${properties})
endfunction()
