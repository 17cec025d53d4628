# The services (design.md §4): one folder per process, thin mains over common/ and the DDS
# support library.
octcal_library(service_support
  SOURCES support/node.cc support/service_main.cc support/conversions.cc support/world_options.cc
          support/detector_options.cc support/in_place_volume.cc support/shared_pages.cc
  DEPS octcal::idl octcal::detection octcal::registration octcal::simulation octcal::io CLI11::CLI11 spdlog::spdlog)
target_compile_definitions(octcal_service_support PRIVATE
  OCTCAL_DEFAULT_PROFILES_FILE="${PROJECT_SOURCE_DIR}/deploy/fastdds_profiles.xml"
  OCTCAL_DEFAULT_SECURITY_DIR="${PROJECT_BINARY_DIR}/security")

# octcal_service(NAME BINARY SOURCES...): the service library octcal::NAME and its executable.
function(octcal_service name binary)
  octcal_library(${name} SOURCES ${ARGN} DEPS octcal::service_support)
  add_executable(${binary} ${name}/main.cc)
  target_link_libraries(${binary} PRIVATE octcal::${name} octcal_warnings)
endfunction()

octcal_service(robot_controller octcal-robot robot_controller/robot_controller.cc)
octcal_service(acquisition octcal-acquisition acquisition/acquisition.cc)
octcal_service(tip_detection octcal-tip-detection tip_detection/tip_detection.cc)
octcal_service(distortion_correction octcal-distortion distortion_correction/distortion_correction.cc)
octcal_service(transform_estimation octcal-estimation transform_estimation/transform_estimation.cc)

# Debian's OpenIGTLinkConfig.cmake defines no target; import the library directly.
find_path(OPENIGTLINK_INCLUDE_DIR igtlServerSocket.h PATH_SUFFIXES openigtlink REQUIRED)
find_library(OPENIGTLINK_LIBRARY OpenIGTLink REQUIRED)
add_library(OpenIGTLink::OpenIGTLink UNKNOWN IMPORTED)
set_target_properties(OpenIGTLink::OpenIGTLink PROPERTIES IMPORTED_LOCATION "${OPENIGTLINK_LIBRARY}"
                      INTERFACE_INCLUDE_DIRECTORIES "${OPENIGTLINK_INCLUDE_DIR}")
octcal_service(navigation_bridge octcal-bridge navigation_bridge/navigation_bridge.cc)
target_link_libraries(octcal_navigation_bridge PUBLIC OpenIGTLink::OpenIGTLink)
octcal_test(conversions_test SOURCES support/conversions_test.cc DEPS octcal::service_support)
octcal_test(shared_pages_test SOURCES support/shared_pages_test.cc DEPS octcal::service_support)
octcal_test(in_place_volume_test SECURE SOURCES support/in_place_volume_test.cc DEPS octcal::service_support)
octcal_test(navigation_bridge_test SECURE SOURCES navigation_bridge/navigation_bridge_test.cc DEPS octcal::navigation_bridge)
octcal_test(acquisition_test SECURE SOURCES acquisition/acquisition_test.cc DEPS octcal::acquisition)
octcal_test(distortion_correction_test SECURE SOURCES distortion_correction/distortion_correction_test.cc
            DEPS octcal::distortion_correction octcal::simulation)
octcal_service(recorder octcal-recorder recorder/recorder.cc recorder/session_file.cc)
target_link_libraries(octcal_recorder PUBLIC octcal::session_proto)
