# Cross build for arm64 (aarch64) Debian 12 gateways with Debian's g++-aarch64-linux-gnu against
# the arm64 Debian root made by tools/arm64-sysroot.sh (docs/arm64.md).
#   cmake -S . -B build-arm64 -G Ninja -DCMAKE_TOOLCHAIN_FILE=cmake/toolchain-aarch64.cmake
#         [-DVIBFUSE_ARM64_SYSROOT=DIR]      (default: build-arm64-sysroot/ in the source tree)
# Every header, library, CMake package and pkg-config file comes from the sysroot only, so no
# amd64 library of the build machine can leak into the link; programs (pkg-config, python3,
# the tests' peers) are the build machine's. Built test binaries run under qemu-user.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)

# try_compile re-reads this file in a fresh project: pass the sysroot on to it.
list(APPEND CMAKE_TRY_COMPILE_PLATFORM_VARIABLES VIBFUSE_ARM64_SYSROOT)
if(NOT VIBFUSE_ARM64_SYSROOT)
  if(DEFINED ENV{VIBFUSE_ARM64_SYSROOT})
    set(VIBFUSE_ARM64_SYSROOT "$ENV{VIBFUSE_ARM64_SYSROOT}")
  else()
    get_filename_component(VIBFUSE_ARM64_SYSROOT "${CMAKE_CURRENT_LIST_DIR}/../build-arm64-sysroot"
                           ABSOLUTE)
  endif()
endif()
set(VIBFUSE_ARM64_SYSROOT "${VIBFUSE_ARM64_SYSROOT}" CACHE PATH
    "arm64 Debian 12 root (tools/arm64-sysroot.sh) to build against and run the tests in")
if(NOT EXISTS "${VIBFUSE_ARM64_SYSROOT}/usr/lib/aarch64-linux-gnu")
  message(FATAL_ERROR "no arm64 sysroot at ${VIBFUSE_ARM64_SYSROOT}: run tools/install-deps.sh arm64")
endif()

set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
set(CMAKE_SYSROOT "${VIBFUSE_ARM64_SYSROOT}")
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)
# GCC's aarch64 note that passing std::pair<double, double> changed in GCC 10.1 concerns linking
# with objects of older compilers; everything here is built by one GCC 12.
set(CMAKE_CXX_FLAGS_INIT "-Wno-psabi")

# find_* search the sysroot only (CMAKE_SYSROOT is the find root); programs the build machine.
set(CMAKE_FIND_ROOT_PATH "${VIBFUSE_ARM64_SYSROOT}")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

# pkg-config (libmodbus, libsystemd, libmosquitto): the sysroot's .pc files only, their paths
# prefixed with the sysroot. PKG_CONFIG_LIBDIR replaces the default search path (the build
# machine's amd64 .pc files); PKG_CONFIG_PATH would only add to it.
set(ENV{PKG_CONFIG_SYSROOT_DIR} "${VIBFUSE_ARM64_SYSROOT}")
set(ENV{PKG_CONFIG_LIBDIR}
    "${VIBFUSE_ARM64_SYSROOT}/usr/lib/aarch64-linux-gnu/pkgconfig:${VIBFUSE_ARM64_SYSROOT}/usr/share/pkgconfig")
set(ENV{PKG_CONFIG_PATH} "")

# ctest (and gtest discovery) run arm64 binaries through qemu-user with the sysroot's dynamic
# loader and libraries. QEMU_LD_PREFIX rather than -L so that arm64 programs a test starts
# itself (through binfmt_misc) find them too.
set(VIBFUSE_QEMU_AARCH64 /usr/bin/qemu-aarch64-static)
if(NOT EXISTS ${VIBFUSE_QEMU_AARCH64})
  message(FATAL_ERROR "no ${VIBFUSE_QEMU_AARCH64}: run tools/install-deps.sh arm64")
endif()
set(CMAKE_CROSSCOMPILING_EMULATOR
    "/usr/bin/env;QEMU_LD_PREFIX=${VIBFUSE_ARM64_SYSROOT};${VIBFUSE_QEMU_AARCH64}")
