add_subdirectory(volume)
add_subdirectory(distortion)
add_subdirectory(io)
add_subdirectory(simulation)
