# Short programs that use geosem as a library (built with the project; not installed).
add_executable(map_sequence map_sequence.cc)
target_link_libraries(map_sequence PRIVATE geosem_options geosem::pipeline)
