include(GoogleTest)

# Per-test bound in seconds; sanitizer builds (tools/ci-asan.sh) raise it, their code being slower.
set(VIBFUSE_TEST_TIMEOUT_S 180 CACHE STRING "ctest TIMEOUT of each GoogleTest test, s")

# vibfuse_add_test(<name> SOURCES ... DEPS ...): one GoogleTest binary in build/bin, its tests
# registered with ctest individually (discovered when ctest runs, so sanitizer builds work).
function(vibfuse_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  # One translation unit per test binary: GoogleTest's, Asio's and Eigen's headers are parsed
  # once per binary instead of once per source, which every CI build (native, ASan, arm64) pays.
  set_target_properties(${name} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
  # GCC flags a TEST_F fixture in an anonymous namespace once its file is included by the unity
  # source; each binary is still one translation unit, so the internal linkage is what is meant.
  target_compile_options(${name} PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-subobject-linkage>)
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main GTest::gmock
                        vibfuse::warnings)
  gtest_discover_tests(${name} DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 60
                       PROPERTIES LABELS "${ARG_LABELS}" TIMEOUT ${VIBFUSE_TEST_TIMEOUT_S})
endfunction()

# A cross build (cmake/toolchain-aarch64.cmake, docs/arm64.md) runs the unit and component tiers
# under qemu-user. The integration tier (the vibfused process driven by Python with Prometheus,
# Chromium, mosquitto, docker files) and the CAN VM (an x86-64 kernel under qemu-system-x86) stay
# native: the arm64 daemon itself is checked by installing its .deb into an arm64 root.
set(VIBFUSE_NATIVE_ONLY_TESTS "")
if(CMAKE_CROSSCOMPILING)
  set(VIBFUSE_NATIVE_ONLY_TESTS integration can_vm)
endif()

file(GLOB children LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(child ${children})
  get_filename_component(child_name ${child} NAME)
  if(child_name IN_LIST VIBFUSE_NATIVE_ONLY_TESTS)
    continue()
  endif()
  if(IS_DIRECTORY ${child} AND EXISTS ${child}/CMakeLists.txt)
    add_subdirectory(${child})
  endif()
endforeach()
