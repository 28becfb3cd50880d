# Modbus plugin tests: the pure decoder (always), and the plugin against real peers (pymodbus
# server over TCP and over a socat pty pair for RTU; a silent TCP listener) once the plugin builds.
vibfuse_add_test(modbus_registers_test
  SOURCES registers_test.cpp
  DEPS vibfuse::modbus_registers
  LABELS modbus)
target_compile_definitions(modbus_registers_test PRIVATE VIBFUSE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

if(TARGET vibfuse::source_modbus)
  vibfuse_add_test(modbus_peers_test
    SOURCES peers_test.cpp
    DEPS vibfuse::source_modbus
    LABELS modbus)
  target_compile_definitions(modbus_peers_test PRIVATE
    VIBFUSE_MODBUS_PEER="${CMAKE_CURRENT_SOURCE_DIR}/peer_server.py")
endif()
