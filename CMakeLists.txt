cmake_minimum_required(VERSION 3.25)
project(vibfuse VERSION 0.1.0 LANGUAGES CXX C)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(VIBFUSE_WERROR "Treat compiler warnings as errors" ON)
option(VIBFUSE_BUILD_TESTS "Build the test suite" ON)
option(VIBFUSE_BUILD_BENCH "Build the benchmarks" ON)
option(VIBFUSE_FUZZ "Build libFuzzer targets (needs clang)" OFF)
set(VIBFUSE_SANITIZE "" CACHE STRING "Sanitizer to build with: address, thread, undefined or empty")

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
list(APPEND CMAKE_MODULE_PATH ${CMAKE_SOURCE_DIR}/cmake)
include(VibfuseOptions)
include(VibfuseDeps)

if(VIBFUSE_BUILD_TESTS)
  enable_testing()
endif()

# One library target per component; the daemon is the composition root. Components are added in
# dependency order, and only if present, so the tree builds at every step of its growth.
foreach(component config series fusion acquisition outputs daemon)
  if(EXISTS ${CMAKE_SOURCE_DIR}/${component}/CMakeLists.txt)
    add_subdirectory(${component})
  endif()
endforeach()
if(VIBFUSE_BUILD_TESTS AND EXISTS ${CMAKE_SOURCE_DIR}/tests/CMakeLists.txt)
  add_subdirectory(tests)
endif()
if(VIBFUSE_BUILD_BENCH AND EXISTS ${CMAKE_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()

# Install rules (binary, systemd unit, example config, docs) and the CPack .deb: `make install`,
# `make package` (cmake/VibfusePackaging.cmake).
include(VibfusePackaging)
