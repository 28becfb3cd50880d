# fuzz_config, fuzz_csv, fuzz_stream_msg, fuzz_http_route: libFuzzer targets for the parsers of
# the daemon's own inputs (the YAML config loader with every plugin's schema, the vibfuse-csv
# replay reader, the stream server's client messages, the HTTP server's routing and query
# parsing). They link the project's libraries, which VIBFUSE_FUZZ builds with
# -fsanitize=fuzzer-no-link,address,undefined (cmake/VibfuseOptions.cmake) so libFuzzer's
# coverage reaches into them. Run: build-fuzz/bin/fuzz_config tests/fuzz/corpus/config
set(vibfuse_app_fuzz_deps_fuzz_config vibfuse::engine)
set(vibfuse_app_fuzz_deps_fuzz_csv vibfuse::source_simulated)
set(vibfuse_app_fuzz_deps_fuzz_stream_msg vibfuse::stream)
set(vibfuse_app_fuzz_deps_fuzz_http_route vibfuse::web)
set(vibfuse_app_fuzz_corpus_fuzz_config config)
set(vibfuse_app_fuzz_corpus_fuzz_csv csv)
set(vibfuse_app_fuzz_corpus_fuzz_stream_msg stream_msg)
set(vibfuse_app_fuzz_corpus_fuzz_http_route http_route)
foreach(t fuzz_config fuzz_csv fuzz_stream_msg fuzz_http_route)
  if(NOT TARGET ${vibfuse_app_fuzz_deps_${t}})
    continue()
  endif()
  add_executable(${t} ${CMAKE_CURRENT_LIST_DIR}/${t}.cpp)
  target_link_options(${t} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(${t} PRIVATE ${vibfuse_app_fuzz_deps_${t}} vibfuse::warnings)
  add_test(NAME ${t}_corpus
           COMMAND ${t} -runs=0 ${CMAKE_CURRENT_LIST_DIR}/corpus/${vibfuse_app_fuzz_corpus_${t}})
  set_tests_properties(${t}_corpus PROPERTIES LABELS "fuzz" TIMEOUT 120)
endforeach()
