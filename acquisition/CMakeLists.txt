# Acquisition: the scenario generator (pure), the block transport and plugin host (core), and the
# source plugins, each its own library so the daemon links only what it registers.
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/scenarios/CMakeLists.txt)
  add_subdirectory(scenarios)
endif()

file(GLOB acquisition_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
if(acquisition_sources)
  vibfuse_add_library(acquisition
    SOURCES ${acquisition_sources}
    PUBLIC_DEPS vibfuse::config vibfuse::series Boost::headers Threads::Threads
    PRIVATE_DEPS spdlog::spdlog)
endif()

foreach(plugin simulated modbus can)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${plugin}/CMakeLists.txt)
    add_subdirectory(${plugin})
  endif()
endforeach()
