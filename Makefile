# Front door. `make run` and `make test` work on a fresh Debian 12 machine: they install what is
# missing (tools/install-deps.sh, idempotent), configure and build into build/, then run.
# ARCH=arm64 cross builds into build-arm64/ against an arm64 Debian root (docs/arm64.md):
# `make package ARCH=arm64` gives the arm64 .deb, `make test ARCH=arm64` runs the unit and
# component tests under qemu-user.
ARCH ?=
CONFIG ?= config/examples/simulated.yaml
JOBS ?= $(shell nproc)
CMAKE_FLAGS ?=
DEPS_BUILD = build
DEPS_TEST = test
CTEST_EXCLUDE =
ifeq ($(ARCH),arm64)
BUILD_DIR ?= build-arm64
# -O2 as the native package, without the debug info the package strips anyway (it halves the
# cross build's time, which CI pays in full).
BUILD_TYPE ?= Release
ARM64_SYSROOT ?= $(CURDIR)/build-arm64-sysroot
export VIBFUSE_ARM64_SYSROOT = $(ARM64_SYSROOT)
CMAKE_FLAGS += -DCMAKE_TOOLCHAIN_FILE=$(CURDIR)/cmake/toolchain-aarch64.cmake \
  -DVIBFUSE_ARM64_SYSROOT=$(ARM64_SYSROOT) -DVIBFUSE_BUILD_BENCH=OFF \
  '-DCMAKE_CXX_FLAGS_RELEASE=-O2 -DNDEBUG' '-DCMAKE_C_FLAGS_RELEASE=-O2 -DNDEBUG'
# ccache (tools/arm64-sysroot.sh installs it) for the cross compiler: a CI machine that keeps
# its cache rebuilds only what changed. CCACHE_BASEDIR keys it on paths relative to the clone,
# so a fresh clone elsewhere hits too (no -g here, so the build directory is not hashed).
ifneq ($(shell command -v ccache 2>/dev/null),)
CMAKE_FLAGS += -DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache
export CCACHE_BASEDIR ?= $(CURDIR)
endif
DEPS_BUILD = arm64
DEPS_TEST = test arm64
# Beyond the fusion tests' watchdog under qemu-user (docs/arm64.md).
CTEST_EXCLUDE = -E '^LongRun\.ThirtyDaysJointStaysHealthy$$'
else ifneq ($(ARCH),)
$(error ARCH=$(ARCH): only arm64 is cross built (or leave ARCH unset for a native build))
endif
BUILD_DIR ?= build
BUILD_TYPE ?= RelWithDebInfo

.PHONY: all deps deps-test configure build run test install package clean format

all: build

deps:
	tools/install-deps.sh $(DEPS_BUILD)

deps-test:
	tools/install-deps.sh $(DEPS_TEST)

$(BUILD_DIR)/build.ninja:
	cmake -S . -B $(BUILD_DIR) -G Ninja -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) $(CMAKE_FLAGS)

configure: $(BUILD_DIR)/build.ninja

build: deps configure
	cmake --build $(BUILD_DIR) -j $(JOBS)

run: build
	@if [ -x $(BUILD_DIR)/bin/vibfused ]; then \
	  exec $(BUILD_DIR)/bin/vibfused --config $(CONFIG); \
	else \
	  exec $(BUILD_DIR)/bin/vibfuse-bench paper; \
	fi

test: deps-test configure
	cmake --build $(BUILD_DIR) -j $(JOBS)
	cd $(BUILD_DIR) && ctest --output-on-failure -j $(JOBS) --timeout 600 $(CTEST_EXCLUDE)

# Installs binary, systemd unit, /etc/vibfuse/vibfused.yaml and docs (PREFIX, default /usr/local;
# DESTDIR honoured). `make package` builds the Debian package into $(BUILD_DIR)/ instead.
PREFIX ?= /usr/local
install: build
	cmake --install $(BUILD_DIR) --prefix $(PREFIX)

package: build
	cd $(BUILD_DIR) && cpack -G DEB

format:
	git ls-files '*.cpp' '*.hpp' | xargs clang-format -i

clean:
	rm -rf $(BUILD_DIR)
