# All dependencies are Debian 12 packages (tools/install-deps.sh installs them).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(prometheus-cpp REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
# The command-line parsers of vibfused, vibfuse-tap and vibfuse-bench (header-only), linked as
# vibfuse::cli: GCC 12 reports -Wnull-dereference inside CLI11's inlined std::string code (a false
# positive emitted after inlining, which no pragma in a system header reaches, as with Asio in
# outputs/stream), so the three executables' sources go without that one warning.
find_package(CLI11 CONFIG REQUIRED)
add_library(vibfuse_cli INTERFACE)
add_library(vibfuse::cli ALIAS vibfuse_cli)
target_link_libraries(vibfuse_cli INTERFACE CLI11::CLI11)
target_compile_options(vibfuse_cli INTERFACE -Wno-null-dereference)
find_package(OpenSSL REQUIRED)
find_package(PkgConfig REQUIRED)
# The plugins' own libraries (libmodbus, libmosquitto, libsystemd, SocketCAN): VIBFUSE_WITH_*.
include(VibfusePlugins)
if(VIBFUSE_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
if(VIBFUSE_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()
