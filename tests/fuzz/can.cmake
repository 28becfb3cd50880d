# fuzz_can_frame and fuzz_candump: libFuzzer targets for the CAN frame decoder and the candump
# log parser (included by tests/fuzz/CMakeLists.txt when VIBFUSE_FUZZ=ON with clang). The CAN
# sources are compiled in directly so they carry the fuzzer's coverage instrumentation.
# Run: build-fuzz/bin/fuzz_candump tests/fuzz/corpus/candump -max_total_time=60
set(vibfuse_can_fuzz_sources_fuzz_can_frame ${PROJECT_SOURCE_DIR}/acquisition/can/src/decoder.cpp)
set(vibfuse_can_fuzz_sources_fuzz_candump ${PROJECT_SOURCE_DIR}/acquisition/can/src/candump.cpp)
set(vibfuse_can_fuzz_corpus_fuzz_can_frame can)
set(vibfuse_can_fuzz_corpus_fuzz_candump candump)
foreach(t fuzz_can_frame fuzz_candump)
  add_executable(${t} ${CMAKE_CURRENT_LIST_DIR}/${t}.cpp ${vibfuse_can_fuzz_sources_${t}})
  # acquisition/include: the decoder counts tacho pulses with the header-only PulseCounter.
  target_include_directories(${t} PRIVATE ${PROJECT_SOURCE_DIR}/acquisition/can/include
                                          ${PROJECT_SOURCE_DIR}/acquisition/include)
  target_compile_definitions(${t} PRIVATE VIBFUSE_FUZZ_MAIN)
  target_compile_options(${t} PRIVATE -fsanitize=fuzzer,address,undefined
                         -fno-sanitize-recover=undefined)
  target_link_options(${t} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(${t} PRIVATE vibfuse::warnings)
  add_test(NAME ${t}_corpus
           COMMAND ${t} -runs=0 ${CMAKE_CURRENT_LIST_DIR}/corpus/${vibfuse_can_fuzz_corpus_${t}})
  set_tests_properties(${t}_corpus PROPERTIES LABELS "can;fuzz" TIMEOUT 60)
endforeach()
