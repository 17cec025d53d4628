# DDS Security credentials for the tests that run participants (one-host deployment), made
# afresh by every test run (the fixture's setup), never committed.
add_test(NAME security_credentials
         COMMAND sh -c "rm -rf '${OCTCAL_TEST_SECURITY_DIR}' && \
                        '${PROJECT_SOURCE_DIR}/deploy/security/make-credentials.sh' init '${OCTCAL_TEST_SECURITY_DIR}'")
set_tests_properties(security_credentials PROPERTIES FIXTURES_SETUP octcal_credentials LABELS security)

octcal_test(cli_test SOURCES cli_test.cc DEPS octcal::io)
target_compile_definitions(cli_test PRIVATE OCTCAL_BINARY="$<TARGET_FILE:octcal>"
                                            OCTCAL_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data")
add_dependencies(cli_test octcal)
octcal_test(deploy_profiles_test SOURCES deploy_profiles_test.cc DEPS fastrtps LABELS topology)
target_include_directories(deploy_profiles_test PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(deploy_profiles_test PRIVATE
  OCTCAL_PROFILES_FILE="${PROJECT_SOURCE_DIR}/deploy/fastdds_profiles.xml"
  OCTCAL_OR_PROFILES_FILE="${PROJECT_SOURCE_DIR}/deploy/or/fastdds_profiles.xml")
octcal_test(pipeline_test SECURE SOURCES pipeline_test.cc process.cc DEPS Eigen3::Eigen nlohmann_json::nlohmann_json LABELS security)
target_include_directories(pipeline_test PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(pipeline_test PRIVATE OCTCAL_BINARY="$<TARGET_FILE:octcal>"
  OCTCAL_SERVICES_DIR="$<TARGET_FILE_DIR:octcal-robot>")
add_dependencies(pipeline_test octcal octcal-recorder octcal-robot octcal-acquisition octcal-tip-detection octcal-distortion
  octcal-estimation)
octcal_test(track_cli_test SOURCES track_cli_test.cc DEPS octcal::estimation octcal::io Eigen3::Eigen
            nlohmann_json::nlohmann_json)
target_compile_definitions(track_cli_test PRIVATE OCTCAL_BINARY="$<TARGET_FILE:octcal>")
target_include_directories(track_cli_test PRIVATE ${PROJECT_SOURCE_DIR})
add_dependencies(track_cli_test octcal)

# The attack tests (docs/security.md): octcal_intruder against the secured services.
add_executable(octcal_intruder dds_intruder.cc)
target_link_libraries(octcal_intruder PRIVATE octcal::dds CLI11::CLI11 nlohmann_json::nlohmann_json
                      octcal_warnings)
target_compile_definitions(octcal_intruder PRIVATE
  OCTCAL_PROFILES_FILE="${PROJECT_SOURCE_DIR}/deploy/fastdds_profiles.xml")
octcal_test(security_test SECURE SOURCES security_test.cc process.cc DEPS nlohmann_json::nlohmann_json LABELS security)
target_include_directories(security_test PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(security_test PRIVATE OCTCAL_BINARY="$<TARGET_FILE:octcal>"
  OCTCAL_SERVICES_DIR="$<TARGET_FILE_DIR:octcal-robot>" OCTCAL_INTRUDER="$<TARGET_FILE:octcal_intruder>"
  OCTCAL_MAKE_CREDENTIALS="${PROJECT_SOURCE_DIR}/deploy/security/make-credentials.sh"
  OCTCAL_PROFILES_FILE="${PROJECT_SOURCE_DIR}/deploy/fastdds_profiles.xml")
add_dependencies(security_test octcal octcal_intruder octcal-robot octcal-acquisition octcal-tip-detection
  octcal-distortion octcal-estimation)

# Who may write what (deploy/security/roles.txt against topics.h and the services), and the
# containers' compose file against the OR topology that the namespace test runs.
add_test(NAME security_roles_test COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/security_roles_test.py)
add_test(NAME compose_test COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/compose_test.py)
set_tests_properties(security_roles_test PROPERTIES LABELS security)
set_tests_properties(compose_test PROPERTIES LABELS "security;topology")
# The operating room's four hosts as network namespaces (root): the pipeline across them,
# secured, against the same run on one host, and a capture of the bridge without plaintext (tiny
# volumes: CI time; `tests/or_topology.sh --size small|full` by hand).
add_test(NAME or_topology_test COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/or_topology.sh --size tiny --reference --capture)
set_tests_properties(or_topology_test PROPERTIES LABELS "security;topology" TIMEOUT 900 RUN_SERIAL TRUE
                     ENVIRONMENT "OCTCAL_BUILD_DIR=${PROJECT_BINARY_DIR}")
# Faults across the hosts (docs/faults.md): the segmentation host's cable pulled for 12 s (beyond
# the 5 s lease: its participants are dropped and found again) after the 10th tip, and the
# navigation host's programs started only after the calibration; same calibration as one host.
add_test(NAME or_topology_link_down_test
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/or_topology.sh --size tiny --reference --domain 82
                 --link-down segmentation-host --down-seconds 12 --late-navigation)
set_tests_properties(or_topology_link_down_test PROPERTIES LABELS "faults;topology" TIMEOUT 900 RUN_SERIAL TRUE
                     ENVIRONMENT "OCTCAL_BUILD_DIR=${PROJECT_BINARY_DIR}")
octcal_test(replay_test SECURE SOURCES replay_test.cc process.cc DEPS Eigen3::Eigen nlohmann_json::nlohmann_json LABELS security)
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
  gtest_discover_tests(writer_exit_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300 LABELS faults
                       FIXTURES_REQUIRED octcal_credentials ENVIRONMENT "OCTCAL_SECURITY_DIR=${OCTCAL_TEST_SECURITY_DIR}")
  add_executable(kill_restart_test kill_restart_test.cc process.cc)
  target_link_libraries(kill_restart_test PRIVATE Eigen3::Eigen nlohmann_json::nlohmann_json GTest::gtest GTest::gtest_main
                        octcal_warnings)
  target_include_directories(kill_restart_test PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(kill_restart_test PRIVATE OCTCAL_BINARY="$<TARGET_FILE:octcal>"
    OCTCAL_SERVICES_DIR="$<TARGET_FILE_DIR:octcal-robot>")
  add_dependencies(kill_restart_test octcal octcal-robot octcal-acquisition octcal-tip-detection octcal-distortion
    octcal-estimation)
  gtest_discover_tests(kill_restart_test DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 400 LABELS faults
                       FIXTURES_REQUIRED octcal_credentials ENVIRONMENT "OCTCAL_SECURITY_DIR=${OCTCAL_TEST_SECURITY_DIR}")
endif()

# The tip detection's live mode (--latest): a writer against a blocked detection, then a running one.
if(OCTCAL_BUILD_TESTS)
  add_executable(burst_writer_helper burst_writer_helper.cc)
  target_link_libraries(burst_writer_helper PRIVATE octcal::dds octcal::io octcal_warnings)
  target_include_directories(burst_writer_helper PRIVATE ${PROJECT_SOURCE_DIR})
  octcal_test(live_mode_test SECURE SOURCES live_mode_test.cc process.cc DEPS nlohmann_json::nlohmann_json Eigen3::Eigen)
  target_include_directories(live_mode_test PRIVATE ${PROJECT_SOURCE_DIR})
  target_compile_definitions(live_mode_test PRIVATE OCTCAL_BINARY="$<TARGET_FILE:octcal>"
    OCTCAL_SERVICES_DIR="$<TARGET_FILE_DIR:octcal-robot>"
    OCTCAL_BURST_WRITER_HELPER="$<TARGET_FILE:burst_writer_helper>")
  add_dependencies(live_mode_test octcal octcal-robot octcal-tip-detection octcal-distortion burst_writer_helper)
endif()
