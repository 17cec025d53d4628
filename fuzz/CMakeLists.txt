# libFuzzer targets (docs/fuzzing.md), built with -DOCTCAL_FUZZ=ON by clang: one fuzzer per
# reader of outside input, the seed corpora made by make_seeds, and a smoke run of each as a
# ctest labelled "fuzz".
set(OCTCAL_FUZZ_SMOKE_SECONDS 20 CACHE STRING "How long each fuzzer's ctest smoke run fuzzes (s)")

add_executable(make_seeds make_seeds.cc)
target_link_libraries(make_seeds PRIVATE octcal::io octcal::estimation octcal::dds_estimation octcal::session
                      octcal_warnings)
set(seeds_dir ${CMAKE_CURRENT_BINARY_DIR}/seeds)
add_custom_command(
  OUTPUT ${seeds_dir}/stamp
  COMMAND ${CMAKE_COMMAND} -E remove_directory ${seeds_dir}
  COMMAND make_seeds ${seeds_dir} ${OCTCAL_SHARED_DATA_DIR}
  COMMAND ${CMAKE_COMMAND} -E touch ${seeds_dir}/stamp
  DEPENDS make_seeds
  COMMENT "fuzz seed corpora"
  VERBATIM)
add_custom_target(fuzz_seeds ALL DEPENDS ${seeds_dir}/stamp)

# octcal_fuzzer(NAME DEPS ... [OPTIONS libFuzzer flags...]): NAME.cc linked with libFuzzer's main,
# and its smoke test: the seeds, then OCTCAL_FUZZ_SMOKE_SECONDS of mutations (new inputs go to a
# scratch corpus, never into the seeds). Any crash, leak, sanitizer report or uncaught exception
# fails the test.
add_custom_target(fuzzers)
function(octcal_fuzzer name)
  cmake_parse_arguments(ARG "" "" "DEPS;OPTIONS" ${ARGN})
  add_executable(${name} ${name}.cc)
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} octcal_warnings)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(${name} fuzz_seeds)
  add_dependencies(fuzzers ${name})
  set(scratch ${CMAKE_CURRENT_BINARY_DIR}/scratch/${name})
  # libFuzzer's -detect_leaks=0 spares the inputs; ASan's own check at exit needs the same.
  set(leaks 1)
  if("-detect_leaks=0" IN_LIST ARG_OPTIONS)
    set(leaks 0)
  endif()
  add_test(NAME fuzz_${name}
           COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=${leaks} UBSAN_OPTIONS=print_stacktrace=1
                   ${CMAKE_CURRENT_SOURCE_DIR}/smoke.sh $<TARGET_FILE:${name}> ${seeds_dir}/${name} ${scratch}
                   ${OCTCAL_FUZZ_SMOKE_SECONDS} ${ARG_OPTIONS})
  set_tests_properties(fuzz_${name} PROPERTIES LABELS fuzz TIMEOUT 300)
endfunction()

# Teem leaks on some refused files (docs/fuzzing.md): no leak checks for the NRRD reader.
octcal_fuzzer(nrrd_fuzzer DEPS octcal::io OPTIONS -detect_leaks=0)
octcal_fuzzer(dataset_fuzzer DEPS octcal::io)
octcal_fuzzer(session_fuzzer DEPS octcal::session)
octcal_fuzzer(state_fuzzer DEPS octcal::estimation octcal::io)
octcal_fuzzer(volume_sample_fuzzer DEPS octcal::dds)
octcal_fuzzer(estimation_sample_fuzzer DEPS octcal::dds_estimation)
