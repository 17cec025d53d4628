add_subdirectory(octcal)
add_subdirectory(bench)
