# Build options of the plugins that need a library beyond the core's: VIBFUSE_WITH_<PLUGIN>.
# ON (the default: each library is a project dependency that tools/install-deps.sh installs)
# makes a missing library a configure error that names its Debian package, instead of the plugin
# dropping out of the build without a word; OFF leaves the plugin out on purpose (the daemon then
# refuses a config that names it, as an unknown type). DEVELOPERS.md lists the options.
option(VIBFUSE_WITH_MODBUS "Modbus TCP/RTU source plugin (libmodbus-dev)" ON)
option(VIBFUSE_WITH_MQTT "MQTT uplink publisher (libmosquitto-dev)" ON)
option(VIBFUSE_WITH_CAN "socketcan and candump source plugins (Linux CAN headers, linux-libc-dev)" ON)
option(VIBFUSE_WITH_SYSTEMD "sd_notify, watchdog and journal logging (libsystemd-dev)" ON)

function(vibfuse_missing_dependency option what package)
  message(FATAL_ERROR "${option} is ON but ${what} was not found. Install the Debian package "
                      "${package} (tools/install-deps.sh installs every dependency), or configure "
                      "with -D${option}=OFF to build without this plugin.")
endfunction()

if(VIBFUSE_WITH_MODBUS)
  pkg_check_modules(MODBUS IMPORTED_TARGET libmodbus)
  if(NOT MODBUS_FOUND)
    vibfuse_missing_dependency(VIBFUSE_WITH_MODBUS "libmodbus (pkg-config libmodbus)"
                               libmodbus-dev)
  endif()
endif()
if(VIBFUSE_WITH_MQTT)
  pkg_check_modules(MOSQUITTO IMPORTED_TARGET GLOBAL libmosquitto)
  if(NOT MOSQUITTO_FOUND)
    vibfuse_missing_dependency(VIBFUSE_WITH_MQTT "libmosquitto (pkg-config libmosquitto)"
                               libmosquitto-dev)
  endif()
endif()
if(VIBFUSE_WITH_CAN)
  include(CheckIncludeFileCXX)
  check_include_file_cxx(linux/can/raw.h VIBFUSE_HAVE_LINUX_CAN_RAW_H)
  if(NOT VIBFUSE_HAVE_LINUX_CAN_RAW_H)
    vibfuse_missing_dependency(VIBFUSE_WITH_CAN "the SocketCAN header linux/can/raw.h"
                               linux-libc-dev)
  endif()
endif()
if(VIBFUSE_WITH_SYSTEMD)
  pkg_check_modules(SYSTEMD IMPORTED_TARGET libsystemd)
  if(NOT SYSTEMD_FOUND)
    vibfuse_missing_dependency(VIBFUSE_WITH_SYSTEMD "libsystemd (pkg-config libsystemd)"
                               libsystemd-dev)
  endif()
endif()
message(STATUS "vibfuse plugins: modbus=${VIBFUSE_WITH_MODBUS} mqtt=${VIBFUSE_WITH_MQTT} "
               "can=${VIBFUSE_WITH_CAN} systemd=${VIBFUSE_WITH_SYSTEMD}")
