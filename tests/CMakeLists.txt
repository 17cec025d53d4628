octcal_test(cli_test SOURCES cli_test.cc DEPS octcal::io)
target_compile_definitions(cli_test PRIVATE OCTCAL_BINARY="$<TARGET_FILE:octcal>")
add_dependencies(cli_test octcal)
octcal_test(deploy_profiles_test SOURCES deploy_profiles_test.cc DEPS fastrtps)
target_compile_definitions(deploy_profiles_test PRIVATE
  OCTCAL_PROFILES_FILE="${PROJECT_SOURCE_DIR}/deploy/fastdds_profiles.xml")
