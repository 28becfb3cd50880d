# MQTT uplink publisher (fleet): spool, libmosquitto network thread, payloads (docs/mqtt.md).
# Built with VIBFUSE_WITH_MQTT (default ON; cmake/VibfusePlugins.cmake finds libmosquitto-dev).
if(NOT VIBFUSE_WITH_MQTT)
  message(STATUS "mqtt: VIBFUSE_WITH_MQTT=OFF, publisher not built")
  return()
endif()
vibfuse_add_library(mqtt
  SOURCES src/settings.cpp src/spool.cpp src/payloads.cpp src/link.cpp src/publisher.cpp
  PUBLIC_DEPS vibfuse::outputs vibfuse::config Boost::boost Threads::Threads
  PRIVATE_DEPS vibfuse::recorder PkgConfig::MOSQUITTO spdlog::spdlog prometheus-cpp::core
               nlohmann_json::nlohmann_json)
