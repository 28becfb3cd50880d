// Bounds a test process in wall-clock time (linked into the acquisition and fusion test binaries):
// a test that hangs (a plugin ignoring stop, a lost wake-up) fails CI after a fixed time instead
// of stalling it. Override with VIBFUSE_TEST_WATCHDOG_S (sanitizer builds run slower).
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <thread>

#include <unistd.h>

namespace {
struct Watchdog {
  Watchdog() {
    const char* env = std::getenv("VIBFUSE_TEST_WATCHDOG_S");
    const int seconds = env != nullptr ? std::atoi(env) : 120;
    std::thread([seconds] {
      std::this_thread::sleep_for(std::chrono::seconds(seconds));
      std::fprintf(stderr, "watchdog: test process still running after %d s; aborting\n", seconds);
      _exit(3);
    }).detach();
  }
};
const Watchdog watchdog;
}  // namespace
