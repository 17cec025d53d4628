add_executable(octcal main.cc cli_common.cc simulate_command.cc distortion_calibrate_command.cc
               detect_command.cc dataset_detection.cc calibrate_command.cc live_commands.cc replay_command.cc cdr_republisher.cc experiment_command.cc
               experiment_sweep.cc track_command.cc track_plot.cc)
target_link_libraries(octcal PRIVATE octcal::simulation octcal::evaluation octcal::distortion octcal::io octcal::detection octcal::registration octcal::estimation octcal::dds octcal::detector_options octcal::session CLI11::CLI11
                      pcl_io
                      octcal_warnings)
octcal_test(cdr_republisher_test SECURE SOURCES cdr_republisher_test.cc cdr_republisher.cc DEPS octcal::dds)
install(TARGETS octcal RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
