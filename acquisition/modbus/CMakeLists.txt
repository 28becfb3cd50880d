# The Modbus source plugin. vibfuse::modbus_registers is the pure decoder (no libmodbus, no
# acquisition core) shared with the unit tests and the fuzz target; vibfuse::source_modbus is the
# plugin, built once the acquisition core library exists.
vibfuse_add_library(modbus_registers
  SOURCES src/registers.cpp src/settings.cpp
  PUBLIC_DEPS vibfuse::config)

if(NOT VIBFUSE_WITH_MODBUS)
  message(STATUS "modbus: VIBFUSE_WITH_MODBUS=OFF, plugin not built (the decoder is)")
elseif(TARGET vibfuse::acquisition)
  vibfuse_add_library(source_modbus
    SOURCES src/modbus_source.cpp
    PUBLIC_DEPS vibfuse::modbus_registers vibfuse::acquisition
    PRIVATE_DEPS PkgConfig::MODBUS spdlog::spdlog)
else()
  message(STATUS "modbus: acquisition core library not present yet; plugin not built")
endif()
