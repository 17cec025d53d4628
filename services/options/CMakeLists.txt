# Command-line option sets shared by the services and the `octcal` command: one list of flags,
# one help text and one way to apply them per library.
octcal_library(detector_options SOURCES detector_options.cc DEPS octcal::detection CLI11::CLI11)
octcal_library(world_options SOURCES world_options.cc DEPS octcal::simulation CLI11::CLI11)
