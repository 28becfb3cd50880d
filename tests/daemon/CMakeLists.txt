if(NOT TARGET vibfuse::engine)
  return()
endif()
vibfuse_add_test(daemon_tests
  SOURCES config_test.cpp engine_test.cpp delay_test.cpp reload_test.cpp tacho_test.cpp
          process_link_test.cpp fused_ring_test.cpp series_test.cpp
  DEPS vibfuse::engine
  LABELS daemon)
target_compile_definitions(daemon_tests PRIVATE
  VIBFUSE_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
# Separate binary: it replaces the global operator new to count what the publishers' rings and
# the stream publisher hold.
vibfuse_add_test(daemon_footprint_test
  SOURCES footprint_test.cpp
  DEPS vibfuse::engine prometheus-cpp::core Threads::Threads
  LABELS daemon)

# `cmake --install` into a DESTDIR and `cpack -G DEB` (cmake/VibfusePackaging.cmake). A cross
# build checks its package in an arm64 root instead (tools/ci-arm64.sh).
if(TARGET vibfused AND NOT CMAKE_CROSSCOMPILING)
  add_test(NAME daemon.install_and_package
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${CMAKE_BINARY_DIR}
                   ${CMAKE_SOURCE_DIR})
  set_tests_properties(daemon.install_and_package PROPERTIES TIMEOUT 120 LABELS daemon
                       RUN_SERIAL TRUE)
endif()
