add_subdirectory(octcal)
