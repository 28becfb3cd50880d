# Project-wide compiler settings, applied through the interface target vibfuse_warnings so that
# third-party code is never compiled with our -Werror.
add_library(vibfuse_warnings INTERFACE)
add_library(vibfuse::warnings ALIAS vibfuse_warnings)
target_compile_options(vibfuse_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
                       -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Woverloaded-virtual
                       -Wnull-dereference -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough
                       # Designated initialisers that rely on member defaults are the idiom here.
                       -Wno-missing-field-initializers)
if(VIBFUSE_WERROR)
  target_compile_options(vibfuse_warnings INTERFACE -Werror)
endif()

if(VIBFUSE_FUZZ AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  # The fuzz build instruments every library, so the targets that link them (the config loader,
  # the HTTP routes) are guided by coverage inside library code and checked by ASan/UBSan there.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

if(VIBFUSE_SANITIZE)
  add_compile_options(-fsanitize=${VIBFUSE_SANITIZE} -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${VIBFUSE_SANITIZE})
  if(VIBFUSE_SANITIZE MATCHES "thread" AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # GCC's TSan does not model std::atomic_thread_fence and says so (-Wtsan, an error with
    # -Werror). The seqlocks that use fences (outputs/history.hpp, events.hpp) touch shared data
    # only through atomics, so TSan still checks that no access is plain; the fences' ordering
    # is what their tests' torn-sample counts check.
    add_compile_options(-Wno-tsan)
  endif()
endif()

# Instrumented builds (CI's ASan + UBSan suite, fuzzing, TSan) keep -O2 but only line tables for
# their reports' stack traces, and drop the hot loops' -O3 (VIBFUSE_HOT_OPT, for speed, which
# instrumented code does not measure): stage2.cpp under clang with the sanitizers took 137 s at
# -O2 -g -O3, 108 s at -O1 -g, 81 s at -O2 (or -O1) -gline-tables-only, time CI pays every run.
set(VIBFUSE_HOT_OPT $<$<NOT:$<CONFIG:Debug>>:-O3>)
if(VIBFUSE_FUZZ OR VIBFUSE_SANITIZE)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -gline-tables-only -DNDEBUG")
    set(CMAKE_C_FLAGS_RELWITHDEBINFO "-O2 -gline-tables-only -DNDEBUG")
  else()
    set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g1 -DNDEBUG")
    set(CMAKE_C_FLAGS_RELWITHDEBINFO "-O2 -g1 -DNDEBUG")
  endif()
  set(VIBFUSE_HOT_OPT "")
endif()

# Boost 1.74 Asio's awaitable.hpp uses std::exchange without including <utility>; GCC 12 in C++20
# mode then fails. Every Asio user includes vibfuse/asio.hpp instead of <boost/asio.hpp>.

# vibfuse_add_library(<name> SOURCES ... DEPS ...): a component library vibfuse::<name>.
function(vibfuse_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  if(ARG_SOURCES)
    add_library(vibfuse_${name} STATIC ${ARG_SOURCES})
    target_include_directories(vibfuse_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
    target_link_libraries(vibfuse_${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE vibfuse::warnings
                          ${ARG_PRIVATE_DEPS})
  else()
    add_library(vibfuse_${name} INTERFACE)
    target_include_directories(vibfuse_${name} INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
    target_link_libraries(vibfuse_${name} INTERFACE ${ARG_PUBLIC_DEPS})
  endif()
  add_library(vibfuse::${name} ALIAS vibfuse_${name})
endfunction()
