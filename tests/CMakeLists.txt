octcal_test(cli_test SOURCES cli_test.cc DEPS octcal::io)
target_compile_definitions(cli_test PRIVATE OCTCAL_BINARY="$<TARGET_FILE:octcal>")
add_dependencies(cli_test octcal)
