vibfuse_add_test(orders_test
  SOURCES orders_test.cpp tacho_test.cpp
  DEPS vibfuse::orders
  LABELS orders)
