# modbus-poll subcommand: the Modbus source plugin's achieved poll rate against the pymodbus peer
# of the tests (tests/modbus/peer_server.py) on loopback; libmodbus directly for round trips.
if(TARGET vibfuse::source_modbus)
  target_link_libraries(vibfuse-bench PRIVATE vibfuse::source_modbus PkgConfig::MODBUS
                        Threads::Threads)
  target_compile_definitions(vibfuse-bench PRIVATE
    VIBFUSE_MODBUS_PEER="${PROJECT_SOURCE_DIR}/tests/modbus/peer_server.py")
else()  # VIBFUSE_WITH_MODBUS=OFF: no libmodbus, so no modbus-poll subcommand
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/commands/modbus_poll.cpp PROPERTIES
                              HEADER_FILE_ONLY ON)
endif()
