vibfuse_add_library(fusion
  SOURCES src/channel.cpp src/stage1.cpp src/stage2.cpp src/stage2_design.cpp src/design.cpp
    src/joint.cpp src/joint_design.cpp src/quartz_aided.cpp src/channel_input.cpp
  PUBLIC_DEPS Eigen3::Eigen)
# The per-sample loops are the hot path of the daemon; -O2 (RelWithDebInfo) leaves the drift
# correction loop scalar, -O3 vectorises it.
target_compile_options(vibfuse_fusion PRIVATE ${VIBFUSE_HOT_OPT})
