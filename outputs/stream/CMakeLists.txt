# Waveform streaming: TCP stream server + the waveform/spectrum API and live WebSocket it mounts on
# the daemon's HTTP server (a publisher), its blocking client library, and the vibfuse-tap
# command-line client (sources in tools/vibfuse-tap/).
find_package(fmt REQUIRED)
vibfuse_add_library(stream
  SOURCES src/protocol.cpp src/settings.cpp src/server.cpp src/tcp_clients.cpp src/api.cpp
          src/live.cpp src/client.cpp
  PUBLIC_DEPS vibfuse::outputs vibfuse::config vibfuse::web Boost::headers Threads::Threads
  PRIVATE_DEPS prometheus-cpp::core spdlog::spdlog fmt::fmt Eigen3::Eigen)

add_executable(vibfuse-tap ${CMAKE_CURRENT_SOURCE_DIR}/../../tools/vibfuse-tap/main.cpp)
target_link_libraries(vibfuse-tap PRIVATE vibfuse::stream vibfuse::recorder vibfuse::warnings
                                          vibfuse::cli)
# GCC 12 reports -Wnull-dereference inside inlined Boost.Asio scheduler code (a false positive in
# a system header that pragmas cannot reach, as it is emitted after inlining): off for this file.
set_source_files_properties(src/server.cpp src/tcp_clients.cpp src/live.cpp PROPERTIES COMPILE_OPTIONS
                            -Wno-null-dereference)
