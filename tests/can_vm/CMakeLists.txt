# The SocketCAN end-to-end test: a fully static binary run natively when vcan0 exists, else as the
# init payload of a busybox initramfs under qemu (run.sh prepares and caches the VM in the build
# dir). Skipped (with the reason printed) where neither is possible. Not in sanitizer or fuzz builds
# (VIBFUSE_FUZZ instruments everything with ASan): sanitizer runtimes do not link statically.
if(NOT VIBFUSE_SANITIZE AND NOT VIBFUSE_FUZZ)
  add_executable(can_vm_test vm_test.cpp)
  target_link_libraries(can_vm_test PRIVATE vibfuse::can_core vibfuse::warnings)
  target_link_options(can_vm_test PRIVATE -static)
  add_test(NAME can_vm
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/run.sh $<TARGET_FILE:can_vm_test>
                   ${CMAKE_BINARY_DIR}/can_vm)
  set_tests_properties(can_vm PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 420 LABELS "can;vm")
endif()
