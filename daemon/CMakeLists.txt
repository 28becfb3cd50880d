# vibfuse::engine: the daemon's config model, alignment, fusion thread and pipeline assembly;
# vibfused: the executable (signals, systemd notify, logging, reload) over it.
if(NOT (TARGET vibfuse::fusion AND TARGET vibfuse::acquisition AND TARGET vibfuse::outputs))
  message(STATUS "daemon: waiting for fusion/acquisition/outputs libraries; not built")
  return()
endif()

vibfuse_add_library(engine
  SOURCES src/config.cpp src/config_model.cpp src/builtin_plugins.cpp src/engine.cpp
          src/daemon.cpp src/reload_diff.cpp src/health.cpp src/notify.cpp src/logging.cpp
          src/tacho_link.cpp src/tacho_metrics.cpp
  PUBLIC_DEPS vibfuse::config vibfuse::fusion vibfuse::acquisition vibfuse::outputs
              vibfuse::metrics vibfuse::web vibfuse::orders Threads::Threads spdlog::spdlog
  PRIVATE_DEPS prometheus-cpp::core)
target_compile_definitions(vibfuse_engine PRIVATE VIBFUSE_VERSION="${PROJECT_VERSION}")
if(TARGET PkgConfig::SYSTEMD)
  target_link_libraries(vibfuse_engine PRIVATE PkgConfig::SYSTEMD)
  target_compile_definitions(vibfuse_engine PRIVATE VIBFUSE_HAVE_LIBSYSTEMD=1)
endif()

# Plugin libraries registered in src/builtin_plugins.cpp, linked when they exist in this build.
# Add a library's name here together with its line in builtin_plugins.cpp.
set(vibfuse_plugin_libs source_simulated source_modbus source_can alarms stream recorder mqtt
    orders_publisher)
foreach(lib ${vibfuse_plugin_libs})
  if(TARGET vibfuse::${lib})
    string(TOUPPER ${lib} LIB)
    target_link_libraries(vibfuse_engine PUBLIC vibfuse::${lib})
    target_compile_definitions(vibfuse_engine PRIVATE VIBFUSE_HAVE_${LIB}=1)
  endif()
endforeach()

add_executable(vibfused src/main.cpp)
target_link_libraries(vibfused PRIVATE vibfuse::engine vibfuse::warnings vibfuse::cli)
target_compile_definitions(vibfused PRIVATE VIBFUSE_VERSION="${PROJECT_VERSION}")
install(TARGETS vibfused RUNTIME DESTINATION bin)
