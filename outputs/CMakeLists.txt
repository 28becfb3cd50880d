# Outputs: each publisher area is its own library under outputs/<area>/ (metrics, indicators,
# alarms, waveform streaming, recorder, MQTT uplink). The shared interface is header-only.
vibfuse_add_library(outputs PUBLIC_DEPS vibfuse::config prometheus-cpp::core)
target_include_directories(vibfuse_outputs INTERFACE
  ${CMAKE_SOURCE_DIR}/acquisition/include)

file(GLOB output_areas LIST_DIRECTORIES true ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(area ${output_areas})
  if(IS_DIRECTORY ${area} AND EXISTS ${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
