if(TARGET vibfuse::scenario_eval)
  vibfuse_add_test(paper_test SOURCES paper_test.cpp joint_test.cpp DEPS vibfuse::scenario_eval LABELS unit)
endif()
