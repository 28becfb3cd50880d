# MQTT uplink: the spool and payloads (no broker), and the real vibfused against a real Debian
# mosquitto broker with a python3-paho-mqtt subscriber (tests/mqtt/mqtt_test.py).
if(NOT TARGET vibfuse::mqtt)
  return()
endif()
vibfuse_add_test(mqtt_spool_tests
  SOURCES spool_test.cpp
  DEPS vibfuse::mqtt nlohmann_json::nlohmann_json
  LABELS mqtt)
target_include_directories(mqtt_spool_tests PRIVATE ${CMAKE_SOURCE_DIR}/outputs/mqtt/include)

# The broker tests are integration tier: native only (tests/CMakeLists.txt).
if(NOT TARGET vibfused OR CMAKE_CROSSCOMPILING)
  return()
endif()
find_program(VIBFUSE_DEBIAN_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
foreach(t delivery_decodes_to_published_values broker_outage_no_gap_in_order
          kill_9_while_broker_down_then_all_delivered spool_limit_drops_oldest_keeps_newest
          tls_with_test_ca wrong_password_and_unknown_host_back_off)
  add_test(NAME integration.mqtt.${t}
           COMMAND ${VIBFUSE_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/mqtt_test.py
                   $<TARGET_FILE:vibfused> MqttTest.test_${t})
  set_tests_properties(integration.mqtt.${t} PROPERTIES TIMEOUT 120 LABELS "integration;mqtt"
                       RUN_SERIAL TRUE)
endforeach()
