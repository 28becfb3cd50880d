# Integration tests of the real vibfused process, driven by Debian's python3 (no pip).
if(NOT TARGET vibfused)
  return()
endif()
find_package(Python3 COMPONENTS Interpreter)
if(NOT Python3_Interpreter_FOUND)
  message(STATUS "integration tests: python3 not found, not registered")
  return()
endif()
foreach(t metrics_move_and_pass_promtool prometheus_scrapes_it sighup_reload_valid_and_invalid
          sigterm_exits_zero_within_one_second systemd_notify_protocol
          watchdog_stops_when_fusion_stalls check_config version_and_help
          check_config_refuses_bad_paths start_refuses_bad_paths
          sighup_reload_of_bad_paths_keeps_running early_and_unused_signals_do_not_kill
          early_sigterm_stops_cleanly)
  add_test(NAME integration.vibfused.${t}
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/vibfused_test.py
                   $<TARGET_FILE:vibfused> VibfusedTest.test_${t})
  # Each test owns its ports (chosen free) and temp dir, but they share 2 cores: run alone.
  set_tests_properties(integration.vibfused.${t} PROPERTIES TIMEOUT 90 LABELS integration
                       RUN_SERIAL TRUE)
endforeach()

add_test(NAME integration.systemd_unit
         COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/systemd_unit_test.sh
                 ${CMAKE_SOURCE_DIR}/systemd/vibfused.service $<TARGET_FILE:vibfused>)
set_tests_properties(integration.systemd_unit PROPERTIES TIMEOUT 60 LABELS integration
                     SKIP_REGULAR_EXPRESSION "SKIP:")

# docker/ checked without an engine (tests/integration/docker_files_test.py).
foreach(t config_is_the_example_on_all_interfaces vibfused_accepts_it
          ports_exposed_published_and_scraped compose_config_where_the_client_allows)
  add_test(NAME integration.docker.${t}
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/docker_files_test.py
                   $<TARGET_FILE:vibfused> DockerFilesTest.test_${t})
  set_tests_properties(integration.docker.${t} PROPERTIES TIMEOUT 90 LABELS integration)
endforeach()

# A Modbus source end to end against a pymodbus peer; every example as a whole daemon config.
# Debian's python3, where python3-pymodbus lives.
find_program(VIBFUSE_DEBIAN_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH)
foreach(t samples_state_reconnect_gap_and_promtool examples_check_config)
  add_test(NAME integration.modbus_e2e.${t}
           COMMAND ${VIBFUSE_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/modbus_e2e_test.py
                   $<TARGET_FILE:vibfused> ModbusE2ETest.test_${t})
  set_tests_properties(integration.modbus_e2e.${t} PROPERTIES TIMEOUT 90 LABELS integration
                       RUN_SERIAL TRUE)
endforeach()

# The web UI in headless Chromium (Debian chromium, chromium-driver, python3-selenium): live plots
# read back from the page, acknowledgement with and without the token. The screenshot is left in
# the build tree (tests/integration/browser-channel.png) as the test's artifact.
add_test(NAME integration.browser.live_plots_and_acknowledge
         COMMAND ${VIBFUSE_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/browser_test.py
                 $<TARGET_FILE:vibfused> ${CMAKE_CURRENT_BINARY_DIR}/browser-channel.png)
set_tests_properties(integration.browser.live_plots_and_acknowledge PROPERTIES TIMEOUT 120
                     LABELS "integration;web" RUN_SERIAL TRUE)
# The same over HTTPS/WSS (a self-signed certificate made by the test with the openssl CLI).
add_test(NAME integration.browser.live_plots_and_acknowledge_over_tls
         COMMAND ${VIBFUSE_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/browser_test.py
                 $<TARGET_FILE:vibfused> ${CMAKE_CURRENT_BINARY_DIR}/browser-channel-tls.png tls)
set_tests_properties(integration.browser.live_plots_and_acknowledge_over_tls PROPERTIES
                     TIMEOUT 120 LABELS "integration;web" RUN_SERIAL TRUE)

# Order tracking end to end: the mine-runup rotor's run-up table and a lost tacho
# (tests/integration/orders_test.py, docs/orders.md).
add_test(NAME integration.orders.run_up_bode_and_lost_tacho
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/orders_test.py
                 $<TARGET_FILE:vibfused> OrdersTest.test_run_up_bode_and_lost_tacho)
set_tests_properties(integration.orders.run_up_bode_and_lost_tacho PROPERTIES TIMEOUT 120
                     LABELS integration RUN_SERIAL TRUE)

# The command lines (CLI11) of vibfused, vibfuse-tap and vibfuse-bench: documented options,
# and what used to be dropped or overridden silently now a usage error (tests/integration/cli_test.py).
if(TARGET vibfuse-tap AND VIBFUSE_BUILD_BENCH)  # bench/ is added after tests/
  foreach(t tap_stats_with_csv_or_wav_is_refused tap_usage_errors tap_connect_wants_host_port
            bench_daemon_trailing_option_is_not_dropped bench_subcommands_refuse_bad_options
            vibfused_one_action_per_run)
    add_test(NAME integration.cli.${t}
             COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.py
                     $<TARGET_FILE:vibfused> $<TARGET_FILE:vibfuse-tap>
                     $<TARGET_FILE:vibfuse-bench> CliTest.test_${t})
    set_tests_properties(integration.cli.${t} PROPERTIES TIMEOUT 120 LABELS integration)
  endforeach()
endif()

# VIBFUSE_WITH_<PLUGIN>: a missing plugin library fails the configure step (three scratch
# configures with an empty pkg-config path).
add_test(NAME integration.build_options.missing_library_fails_configure
         COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/build_options_test.sh ${CMAKE_SOURCE_DIR}
                 ${CMAKE_COMMAND})
set_tests_properties(integration.build_options.missing_library_fails_configure PROPERTIES
                     TIMEOUT 300 LABELS integration)

# Operating states from a process value read as its own stream (channels[].process_stream): a
# load register on the pymodbus peer, written by the test (tests/integration/process_stream_test.py).
foreach(t states_follow_the_load_register check_config_refuses_a_fused_or_missing_stream)
  add_test(NAME integration.process_stream.${t}
           COMMAND ${VIBFUSE_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/process_stream_test.py
                   $<TARGET_FILE:vibfused> ProcessStreamTest.test_${t})
  set_tests_properties(integration.process_stream.${t} PROPERTIES TIMEOUT 120
                       LABELS integration RUN_SERIAL TRUE)
endforeach()

# Tacho pulse streams from a Modbus DAQ (pulse counter and pulse-time block) against the pymodbus
# peer (tests/integration/tacho_modbus_test.py, docs/orders.md).
foreach(t pulse_counter_wrap_repeat_and_reverse pulse_time_block)
  add_test(NAME integration.tacho_modbus.${t}
           COMMAND ${VIBFUSE_DEBIAN_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/tacho_modbus_test.py
                   $<TARGET_FILE:vibfused> TachoModbusTest.test_${t})
  set_tests_properties(integration.tacho_modbus.${t} PROPERTIES TIMEOUT 90 LABELS integration
                       RUN_SERIAL TRUE)
endforeach()

# Twenty SIGHUP reloads with a real vibfuse-tap connected and a continuous recorder writing: no
# sample index lost or repeated in either (tests/integration/reload_tap_test.py, issue 15).
if(TARGET vibfuse-tap)
  add_test(NAME integration.reload.tap_and_recordings_continuous_across_20_reloads
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/reload_tap_test.py
                   $<TARGET_FILE:vibfused> $<TARGET_FILE:vibfuse-tap>)
  set_tests_properties(integration.reload.tap_and_recordings_continuous_across_20_reloads
                       PROPERTIES TIMEOUT 120 LABELS integration RUN_SERIAL TRUE)
endif()

# vibfuse-bench soak: a 30-minute soak at 10.24 kHz measures for real and passes; a check that
# cannot hold fails it (tests/integration/soak_test.py; the 30-day figures: bench/RESULTS.md).
if(VIBFUSE_BUILD_BENCH)
  foreach(t short_soak_measures_and_passes a_check_that_cannot_hold_fails_the_run
            impossible_tolerances_are_refused)
    add_test(NAME integration.soak.${t}
             COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/soak_test.py
                     $<TARGET_FILE:vibfuse-bench> SoakTest.test_${t})
    set_tests_properties(integration.soak.${t} PROPERTIES TIMEOUT 120 LABELS "integration;bench"
                         RUN_SERIAL TRUE)
  endforeach()
endif()
