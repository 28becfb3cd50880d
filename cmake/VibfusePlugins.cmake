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

# vibfuse_plugin_library(OPTION PREFIX MODULE PACKAGE [GLOBAL]): with OPTION ON, the pkg-config
# MODULE as PkgConfig::PREFIX, or a configure error naming the Debian PACKAGE.
function(vibfuse_plugin_library option prefix module package)
  if(NOT ${option})
    return()
  endif()
  pkg_check_modules(${prefix} IMPORTED_TARGET ${ARGN} ${module})
  if(NOT ${prefix}_FOUND)
    vibfuse_missing_dependency(${option} "${module} (pkg-config ${module})" ${package})
  endif()
endfunction()

vibfuse_plugin_library(VIBFUSE_WITH_MODBUS MODBUS libmodbus libmodbus-dev)
vibfuse_plugin_library(VIBFUSE_WITH_MQTT MOSQUITTO libmosquitto libmosquitto-dev GLOBAL)
vibfuse_plugin_library(VIBFUSE_WITH_SYSTEMD SYSTEMD libsystemd libsystemd-dev)
if(VIBFUSE_WITH_CAN)
  include(CheckIncludeFileCXX)
  check_include_file_cxx(linux/can/raw.h VIBFUSE_HAVE_LINUX_CAN_RAW_H)
  if(NOT VIBFUSE_HAVE_LINUX_CAN_RAW_H)
    vibfuse_missing_dependency(VIBFUSE_WITH_CAN "the SocketCAN header linux/can/raw.h"
                               linux-libc-dev)
  endif()
endif()
message(STATUS "vibfuse plugins: modbus=${VIBFUSE_WITH_MODBUS} mqtt=${VIBFUSE_WITH_MQTT} "
               "can=${VIBFUSE_WITH_CAN} systemd=${VIBFUSE_WITH_SYSTEMD}")
