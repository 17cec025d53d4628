# The DDS plumbing every service shares: the participant and typed readers and writers, the
# topics, in-place volumes and their page release, a service's main, and the conversions between
# IDL samples and library types (the core here; detections and registrations in libraries of
# their own, so that a service links only what it uses).
octcal_library(dds
  SOURCES node.cc peer_log.cc log.cc data_sharing_files.cc service_main.cc conversions.cc in_place_volume.cc shared_pages.cc sample_checks.cc
  DEPS octcal::idl octcal::volume octcal::distortion CLI11::CLI11 spdlog::spdlog nlohmann_json::nlohmann_json)
target_compile_definitions(octcal_dds PRIVATE
  OCTCAL_DEFAULT_PROFILES_FILE="${PROJECT_SOURCE_DIR}/deploy/fastdds_profiles.xml"
  OCTCAL_DEFAULT_SECURITY_DIR="${PROJECT_BINARY_DIR}/security")
octcal_library(dds_detection SOURCES detection_conversions.cc DEPS octcal::dds octcal::detection)
octcal_library(dds_registration SOURCES registration_conversions.cc DEPS octcal::dds octcal::registration)
octcal_library(dds_estimation SOURCES estimation_conversions.cc DEPS octcal::dds_registration octcal::estimation)

octcal_test(conversions_test SOURCES conversions_test.cc DEPS octcal::dds)
octcal_test(shared_pages_test SOURCES shared_pages_test.cc DEPS octcal::dds)
octcal_test(in_place_volume_test SECURE SOURCES in_place_volume_test.cc DEPS octcal::dds LABELS security)
octcal_test(estimation_conversions_test SOURCES estimation_conversions_test.cc DEPS octcal::dds_estimation)
octcal_test(sample_checks_test SOURCES sample_checks_test.cc DEPS octcal::dds)
octcal_test(service_main_test SOURCES service_main_test.cc DEPS octcal::dds)
octcal_test(data_sharing_files_test SECURE SOURCES data_sharing_files_test.cc DEPS octcal::dds)
