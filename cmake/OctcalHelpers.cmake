# octcal_library(NAME SOURCES ... DEPS ...): a library octcal_NAME with alias octcal::NAME.
function(octcal_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_library(octcal_${name} ${ARG_SOURCES})
  add_library(octcal::${name} ALIAS octcal_${name})
  target_include_directories(octcal_${name} PUBLIC ${PROJECT_SOURCE_DIR})
  target_link_libraries(octcal_${name} PUBLIC ${ARG_DEPS} PRIVATE octcal_warnings)
endfunction()

# octcal_test(NAME SOURCES ... DEPS ...): a GoogleTest binary whose tests CTest discovers.
function(octcal_test name)
  if(NOT OCTCAL_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main octcal_warnings)
  target_compile_definitions(${name} PRIVATE
    OCTCAL_SHARED_DATA_DIR="${OCTCAL_SHARED_DATA_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()
