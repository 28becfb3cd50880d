# MQTT uplink publisher (fleet): spool, libmosquitto network thread, payloads (docs/mqtt.md).
# Built only when libmosquitto-dev (Debian) is installed; tools/install-deps.sh installs it.
pkg_check_modules(MOSQUITTO IMPORTED_TARGET GLOBAL libmosquitto)
if(NOT MOSQUITTO_FOUND)
  message(STATUS "mqtt: libmosquitto not found, publisher not built")
  return()
endif()
vibfuse_add_library(mqtt
  SOURCES src/settings.cpp src/spool.cpp src/payloads.cpp src/link.cpp src/publisher.cpp
  PUBLIC_DEPS vibfuse::outputs vibfuse::config Boost::boost Threads::Threads
  PRIVATE_DEPS vibfuse::recorder PkgConfig::MOSQUITTO spdlog::spdlog prometheus-cpp::core
               nlohmann_json::nlohmann_json)
