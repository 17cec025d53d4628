# octcal's DDS types: fastddsgen generates C++ from octcal.idl into the build tree at build
# time (design.md §4); nothing generated is committed.
find_program(FASTDDSGEN fastddsgen REQUIRED)
set(generated_dir ${CMAKE_CURRENT_BINARY_DIR}/generated)
set(generated ${generated_dir}/octcal.h ${generated_dir}/octcal.cxx
              ${generated_dir}/octcalPubSubTypes.h ${generated_dir}/octcalPubSubTypes.cxx)
add_custom_command(
  OUTPUT ${generated}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${generated_dir}
  COMMAND ${FASTDDSGEN} -replace -d ${generated_dir} ${CMAKE_CURRENT_SOURCE_DIR}/octcal.idl
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/octcal.idl
  COMMENT "fastddsgen: octcal.idl"
  VERBATIM)
add_library(octcal_idl ${generated})
add_library(octcal::idl ALIAS octcal_idl)
# Generated code: no project warnings on it.
target_include_directories(octcal_idl SYSTEM PUBLIC ${generated_dir})
target_link_libraries(octcal_idl PUBLIC fastcdr fastrtps)
octcal_test(idl_test SOURCES idl_test.cc DEPS octcal::idl)

# The session recording container (Protobuf), also generated at build time.
find_package(Protobuf REQUIRED)
protobuf_generate_cpp(session_sources session_headers session.proto)
add_library(octcal_session_proto ${session_sources} ${session_headers})
add_library(octcal::session_proto ALIAS octcal_session_proto)
target_include_directories(octcal_session_proto SYSTEM PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(octcal_session_proto PUBLIC protobuf::libprotobuf)

# The session file (length-delimited Records, large samples optionally zstd-compressed): written
# by the recorder, read by `octcal replay`.
find_package(zstd REQUIRED)
octcal_library(session SOURCES session_file.cc DEPS octcal::session_proto zstd::libzstd_shared)
octcal_test(session_file_test SOURCES session_file_test.cc DEPS octcal::session)
