# CAN acquisition. can_core is the pure decoder, the candump parser and the SocketCAN receive
# loop: Linux headers, header-only Boost and the acquisition headers only, so it also links into
# the fully static VM test binary. source_can adds the `socketcan` and `candump` plugins
# (settings, StreamWriter adaptation, logging).
vibfuse_add_library(can_core
  SOURCES src/decoder.cpp src/candump.cpp src/socket.cpp src/replay.cpp
  PUBLIC_DEPS Boost::headers Threads::Threads)
target_include_directories(vibfuse_can_core PUBLIC ${PROJECT_SOURCE_DIR}/acquisition/include)

if(NOT VIBFUSE_WITH_CAN)
  message(STATUS "can: VIBFUSE_WITH_CAN=OFF, socketcan and candump plugins not built")
elseif(TARGET vibfuse::acquisition)
  vibfuse_add_library(source_can
    SOURCES src/settings.cpp src/plugin_socketcan.cpp src/plugin_candump.cpp
    PUBLIC_DEPS vibfuse::can_core vibfuse::acquisition vibfuse::config
    PRIVATE_DEPS spdlog::spdlog)
endif()
