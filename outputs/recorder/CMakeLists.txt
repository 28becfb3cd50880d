# Recorder publisher: rotating float32 WAV files per channel and event captures; its WAV writer
# and repair code are also used by vibfuse-tap.
vibfuse_add_library(recorder
  SOURCES src/wav.cpp src/settings.cpp src/recorder.cpp src/continuous.cpp src/event_capture.cpp
          src/storage.cpp src/captures.cpp src/sidecar.cpp src/publisher.cpp
  PUBLIC_DEPS vibfuse::outputs vibfuse::config vibfuse::web Threads::Threads
  PRIVATE_DEPS prometheus-cpp::core spdlog::spdlog nlohmann_json::nlohmann_json)
# GCC 12's -Wnull-dereference false positive inside inlined Boost.Asio (see outputs/stream): the
# publisher loop polls an io_context for capture downloads.
set_source_files_properties(src/publisher.cpp PROPERTIES COMPILE_OPTIONS -Wno-null-dereference)
