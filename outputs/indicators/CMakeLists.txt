# Condition indicators: a pure library (no threads, no I/O). The monitoring publisher that runs it
# lives in outputs/alarms (indicators feed the alarm state machines in-process).
vibfuse_add_library(indicators
  SOURCES src/settings.cpp src/engine.cpp src/short_window.cpp src/spectrum.cpp src/displacement.cpp
  PUBLIC_DEPS vibfuse::config
  PRIVATE_DEPS Eigen3::Eigen vibfuse::outputs)
