# The services (design.md §4): one folder per process, thin mains over common/, the DDS plumbing
# (dds/) and the command-line option sets (options/).
add_subdirectory(dds)
add_subdirectory(options)

# octcal_service(NAME BINARY SOURCES ... DEPS ...): the service library octcal::NAME and its
# executable.
function(octcal_service name binary)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  octcal_library(${name} SOURCES ${ARG_SOURCES} DEPS octcal::dds ${ARG_DEPS})
  add_executable(${binary} ${name}/main.cc)
  target_link_libraries(${binary} PRIVATE octcal::${name} octcal_warnings)
  install(TARGETS ${binary} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()

octcal_service(robot_controller octcal-robot SOURCES robot_controller/robot_controller.cc
               DEPS octcal::world_options octcal::io)
octcal_service(acquisition octcal-acquisition SOURCES acquisition/acquisition.cc
               DEPS octcal::world_options octcal::io)
octcal_service(tip_detection octcal-tip-detection SOURCES tip_detection/tip_detection.cc
               DEPS octcal::dds_detection octcal::detector_options)
octcal_service(distortion_correction octcal-distortion SOURCES distortion_correction/distortion_correction.cc
               DEPS octcal::distortion octcal::io)
octcal_service(transform_estimation octcal-estimation SOURCES transform_estimation/transform_estimation.cc
               DEPS octcal::dds_estimation octcal::io)
octcal_service(recorder octcal-recorder SOURCES recorder/recorder.cc DEPS octcal::session)

# Debian's OpenIGTLinkConfig.cmake defines no target; import the library directly.
find_path(OPENIGTLINK_INCLUDE_DIR igtlServerSocket.h PATH_SUFFIXES openigtlink REQUIRED)
find_library(OPENIGTLINK_LIBRARY OpenIGTLink REQUIRED)
add_library(OpenIGTLink::OpenIGTLink UNKNOWN IMPORTED)
set_target_properties(OpenIGTLink::OpenIGTLink PROPERTIES IMPORTED_LOCATION "${OPENIGTLINK_LIBRARY}"
                      INTERFACE_INCLUDE_DIRECTORIES "${OPENIGTLINK_INCLUDE_DIR}")
octcal_service(navigation_bridge octcal-bridge SOURCES navigation_bridge/navigation_bridge.cc
               DEPS OpenIGTLink::OpenIGTLink)

octcal_test(navigation_bridge_test SECURE SOURCES navigation_bridge/navigation_bridge_test.cc
            DEPS octcal::navigation_bridge octcal::dds_registration)
octcal_test(acquisition_test SECURE SOURCES acquisition/acquisition_test.cc DEPS octcal::acquisition)
octcal_test(distortion_correction_test SECURE SOURCES distortion_correction/distortion_correction_test.cc
            DEPS octcal::distortion_correction octcal::simulation)
