# The daemon's one HTTP server (Boost.Beast): /metrics (prometheus-cpp core's TextSerializer), the
# acknowledgement, overview and trend routes, the web UI embedded from ui/, and the mounts through
# which publishers answer their own routes on their own threads.
set(ui_files index.html app.js style.css vendor/uPlot.iife.min.js vendor/uPlot.min.css)
set(ui_deps "")
foreach(f ${ui_files})
  list(APPEND ui_deps ${CMAKE_CURRENT_SOURCE_DIR}/ui/${f})
endforeach()
set(assets_cpp ${CMAKE_CURRENT_BINARY_DIR}/assets.cpp)
add_custom_command(
  OUTPUT ${assets_cpp}
  COMMAND ${CMAKE_COMMAND} -DOUT=${assets_cpp} -DROOT=${CMAKE_CURRENT_SOURCE_DIR}/ui
          "-DFILES=${ui_files}" -P ${CMAKE_SOURCE_DIR}/cmake/EmbedAssets.cmake
  DEPENDS ${ui_deps} ${CMAKE_SOURCE_DIR}/cmake/EmbedAssets.cmake
  COMMENT "Embedding the web UI"
  VERBATIM)
vibfuse_add_library(web
  SOURCES src/settings.cpp src/http.cpp src/mount.cpp src/routes.cpp src/overview.cpp
          src/server.cpp src/session.cpp src/adopt.cpp src/relay.cpp ${assets_cpp}
  PUBLIC_DEPS vibfuse::outputs vibfuse::config Boost::headers Threads::Threads prometheus-cpp::core
  PRIVATE_DEPS spdlog::spdlog nlohmann_json::nlohmann_json OpenSSL::SSL OpenSSL::Crypto)
# GCC 12 reports -Wnull-dereference inside inlined Boost.Asio scheduler code (a false positive in
# a system header that pragmas cannot reach): off for the files that run the io_context.
set_source_files_properties(src/server.cpp src/session.cpp src/adopt.cpp src/relay.cpp PROPERTIES COMPILE_OPTIONS
                            -Wno-null-dereference)
