# rbd-bench: the flight runtime against LibTorch float32 and XNNPACK (batch 1,
# one thread) on the same weights, with Google Benchmark. Not a test: run it with
# `build/host-release/bin/rbd-bench` (docs/performance.md).
find_package(nlohmann_json 3 REQUIRED)

# Host code that drives the runtime (it reads files and uses std::string):
# not flight code, so not named like the runtime library.
add_library(rbd_bench_path STATIC runtime_path.cpp)
target_include_directories(rbd_bench_path PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(rbd_bench_path PUBLIC rbd::runtime)
target_compile_options(rbd_bench_path PRIVATE ${RBD_HOST_FLOAT_OPTIONS} -Wall -Wextra -Werror)

# The int8 multiply-accumulate loop, with the flight runtime's flags; once as
# they are, once without the auto-vectoriser (the scalar rate).
add_library(rbd_bench_mac_runtime_flags OBJECT int8_mac.cpp)
target_compile_definitions(rbd_bench_mac_runtime_flags PRIVATE RBD_BENCH_MAC_FN=rbd_bench_dot_i8_runtime_flags)
target_compile_options(rbd_bench_mac_runtime_flags PRIVATE ${RBD_FLIGHT_COMPILE_OPTIONS})
add_library(rbd_bench_mac_scalar OBJECT int8_mac.cpp)
target_compile_definitions(rbd_bench_mac_scalar PRIVATE RBD_BENCH_MAC_FN=rbd_bench_dot_i8_scalar)
target_compile_options(rbd_bench_mac_scalar PRIVATE ${RBD_FLIGHT_COMPILE_OPTIONS} -fno-tree-vectorize -fno-tree-slp-vectorize)

# The runtime alone, no LibTorch: peak resident memory of the runtime path,
# and one operation under callgrind (rbd-bench itself cannot run under
# valgrind: a library it loads stops valgrind in its initialiser).
add_executable(rbd-bench-runtime runtime_main.cpp)
target_link_libraries(rbd-bench-runtime PRIVATE rbd_bench_path)
target_compile_definitions(rbd-bench-runtime PRIVATE RBD_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_compile_options(rbd-bench-runtime PRIVATE ${RBD_HOST_FLOAT_OPTIONS} -Wall -Wextra -Werror)

add_executable(rbd-bench bench_main.cpp $<TARGET_OBJECTS:rbd_bench_mac_runtime_flags> $<TARGET_OBJECTS:rbd_bench_mac_scalar>)
target_link_libraries(rbd-bench PRIVATE rbd_bench_path rbd::exporter_torch rbd::datagen benchmark::benchmark
                                        nlohmann_json::nlohmann_json)
target_compile_definitions(rbd-bench PRIVATE RBD_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
target_compile_options(rbd-bench PRIVATE ${RBD_HOST_FLOAT_OPTIONS} -Wall -Wextra)
add_dependencies(rbd-bench rbd-bench-runtime)

# Smoke test (label "bench", outside the default run): a very short pass of
# every benchmark and the table.
add_test(NAME bench_smoke
  COMMAND rbd-bench --benchmark_min_time=0.001 --json ${CMAKE_CURRENT_BINARY_DIR}/bench_smoke.json)
set_tests_properties(bench_smoke PROPERTIES LABELS bench TIMEOUT 600)

# XNNPACK (Debian libxnnpack-dev, with libpthreadpool-dev for its header):
# the same networks as XNNPACK operator chains, timed beside the runtime in
# rbd-bench and checked layer by layer by xnnpack_agreement
# (docs/performance.md, "Against XNNPACK"). Optional: without it rbd-bench
# builds and runs without those rows.
find_path(RBD_XNNPACK_INCLUDE_DIR xnnpack.h)
find_path(RBD_PTHREADPOOL_INCLUDE_DIR pthreadpool.h)
find_library(RBD_XNNPACK_LIBRARY NAMES XNNPACK xnnpack)
if(RBD_XNNPACK_INCLUDE_DIR AND RBD_PTHREADPOOL_INCLUDE_DIR AND RBD_XNNPACK_LIBRARY)
  message(STATUS "XNNPACK: ${RBD_XNNPACK_LIBRARY} (rbd-bench compares against it)")
  add_library(rbd_bench_xnnpack STATIC xnnpack_networks.cpp)
  target_include_directories(rbd_bench_xnnpack SYSTEM PUBLIC ${RBD_XNNPACK_INCLUDE_DIR} ${RBD_PTHREADPOOL_INCLUDE_DIR})
  target_link_libraries(rbd_bench_xnnpack PUBLIC rbd_bench_path ${RBD_XNNPACK_LIBRARY} PRIVATE rbd::schema)
  target_compile_definitions(rbd_bench_xnnpack PUBLIC RBD_HAVE_XNNPACK=1)
  target_compile_options(rbd_bench_xnnpack PRIVATE ${RBD_HOST_FLOAT_OPTIONS} -Wall -Wextra -Werror)
  target_link_libraries(rbd-bench PRIVATE rbd_bench_xnnpack)

  add_executable(xnnpack_agreement xnnpack_agreement_main.cpp)
  target_link_libraries(xnnpack_agreement PRIVATE rbd_bench_xnnpack)
  target_compile_definitions(xnnpack_agreement PRIVATE RBD_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
  target_compile_options(xnnpack_agreement PRIVATE ${RBD_HOST_FLOAT_OPTIONS} -Wall -Wextra -Werror)
  add_test(NAME xnnpack_agreement COMMAND xnnpack_agreement)
  set_tests_properties(xnnpack_agreement PROPERTIES LABELS unit TIMEOUT 60)
else()
  message(STATUS "XNNPACK not found (libxnnpack-dev, libpthreadpool-dev): rbd-bench without the XNNPACK rows")
endif()
