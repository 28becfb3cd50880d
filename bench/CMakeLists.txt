# vibfuse-bench: one binary, one subcommand per file (each registers itself, see command.hpp).
file(GLOB bench_command_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/commands/*.cpp)
add_executable(vibfuse-bench main.cpp ${bench_command_sources})
target_include_directories(vibfuse-bench PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(vibfuse-bench PRIVATE vibfuse::warnings vibfuse::cli)
# Components add what their subcommands need: target_link_libraries(vibfuse-bench PRIVATE ...)
# in bench/commands/<name>.cmake, included here.
file(GLOB bench_command_cmake CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/commands/*.cmake)
foreach(f ${bench_command_cmake})
  include(${f})
endforeach()

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/micro/CMakeLists.txt)
  add_subdirectory(micro)
endif()
