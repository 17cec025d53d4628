octcal_test(cli_test SOURCES cli_test.cc DEPS octcal::io)
target_compile_definitions(cli_test PRIVATE OCTCAL_BINARY="$<TARGET_FILE:octcal>")
add_dependencies(cli_test octcal)
octcal_test(deploy_profiles_test SOURCES deploy_profiles_test.cc DEPS fastrtps)
target_compile_definitions(deploy_profiles_test PRIVATE
  OCTCAL_PROFILES_FILE="${PROJECT_SOURCE_DIR}/deploy/fastdds_profiles.xml")
octcal_test(pipeline_test SOURCES pipeline_test.cc process.cc DEPS Eigen3::Eigen nlohmann_json::nlohmann_json)
target_include_directories(pipeline_test PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(pipeline_test PRIVATE OCTCAL_BINARY="$<TARGET_FILE:octcal>"
  OCTCAL_SERVICES_DIR="$<TARGET_FILE_DIR:octcal-robot>")
add_dependencies(pipeline_test octcal octcal-recorder octcal-robot octcal-acquisition octcal-tip-detection octcal-distortion
  octcal-estimation)
octcal_test(track_cli_test SOURCES track_cli_test.cc DEPS Eigen3::Eigen nlohmann_json::nlohmann_json)
target_compile_definitions(track_cli_test PRIVATE OCTCAL_BINARY="$<TARGET_FILE:octcal>")
target_include_directories(track_cli_test PRIVATE ${PROJECT_SOURCE_DIR})
add_dependencies(track_cli_test octcal)
octcal_test(replay_test SOURCES replay_test.cc process.cc DEPS nlohmann_json::nlohmann_json)
target_include_directories(replay_test PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(replay_test PRIVATE OCTCAL_BINARY="$<TARGET_FILE:octcal>"
  OCTCAL_SERVICES_DIR="$<TARGET_FILE_DIR:octcal-robot>")
add_dependencies(replay_test octcal octcal-recorder octcal-robot octcal-acquisition octcal-tip-detection octcal-distortion
  octcal-estimation)
# The installed package and an out-of-tree consumer of it (find_package(octcal)).
add_test(NAME PackageTest.InstallsAndAConsumerBuildsAgainstIt
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/package_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(PackageTest.InstallsAndAConsumerBuildsAgainstIt PROPERTIES LABELS package TIMEOUT 600)

# Fault tests (label "faults": `ctest -L faults`): real processes killed or leaving mid-stream.
if(OCTCAL_BUILD_TESTS)
  add_executable(volume_writer_helper volume_writer_helper.cc)
  target_link_libraries(volume_writer_helper PRIVATE octcal::dds octcal_warnings)
  target_include_directories(volume_writer_helper PRIVATE ${PROJECT_SOURCE_DIR})
  add_executable(writer_exit_test writer_exit_test.cc process.cc)
  target_link_libraries(writer_exit_test PRIVATE octcal::dds GTest::gtest GTest::gtest_main octcal_warnings)
  target_include_directories(writer_exit_test PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(writer_exit_test PRIVATE OCTCAL_VOLUME_WRITER_HELPER="$<TARGET_FILE:volume_writer_helper>")
  add_dependencies(writer_exit_test volume_writer_helper)
  gtest_discover_tests(writer_exit_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS faults)
  add_executable(kill_restart_test kill_restart_test.cc process.cc)
  target_link_libraries(kill_restart_test PRIVATE Eigen3::Eigen nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main
                        octcal_warnings)
  target_include_directories(kill_restart_test PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(kill_restart_test PRIVATE OCTCAL_BINARY="$<TARGET_FILE:octcal>"
    OCTCAL_SERVICES_DIR="$<TARGET_FILE_DIR:octcal-robot>")
  add_dependencies(kill_restart_test octcal octcal-robot octcal-acquisition octcal-tip-detection octcal-distortion
    octcal-estimation)
  gtest_discover_tests(kill_restart_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 400 LABELS faults)
endif()
