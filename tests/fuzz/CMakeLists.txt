# libFuzzer harnesses of the flight runtime (RBD_FUZZ=ON, clang; README.md).
# The runtime library is instrumented for coverage and built with
# AddressSanitizer and UndefinedBehaviorSanitizer (no recovery: the first
# report is a crash); the harnesses link libFuzzer's main.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "rbd: RBD_FUZZ needs clang (libFuzzer), e.g. cmake --preset fuzz (clang++-14)")
endif()

set(RBD_FUZZ_SECONDS 60 CACHE STRING "Length in seconds of each bounded fuzzing run (ctest -L fuzz)")

set(rbd_fuzz_sanitizers -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
target_compile_options(rbd_runtime PRIVATE -fsanitize=fuzzer-no-link ${rbd_fuzz_sanitizers})
# Everything that links the instrumented runtime needs the sanitizer runtimes.
target_link_options(rbd_runtime INTERFACE -fsanitize=fuzzer-no-link,address,undefined)

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)

# Small valid models (every layer kind, float32 and int8), written at build
# time next to the committed models as seeds of fuzz_model_load.
add_executable(make_seed_models make_seed_models.cpp)
target_link_libraries(make_seed_models PRIVATE rbd::runtime rbd::schema)
target_compile_options(make_seed_models PRIVATE ${rbd_fuzz_sanitizers} ${RBD_HOST_FLOAT_OPTIONS})
set(rbd_fuzz_generated_seeds ${CMAKE_CURRENT_BINARY_DIR}/seeds/fuzz_model_load)
set(rbd_fuzz_small_models)
foreach(name small.f32 small.f32.nodecoder small.int8 small.int8.nodecoder)
  list(APPEND rbd_fuzz_small_models ${rbd_fuzz_generated_seeds}/${name}.rbdm)
endforeach()
add_custom_command(OUTPUT ${rbd_fuzz_small_models}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${rbd_fuzz_generated_seeds}
  COMMAND make_seed_models ${rbd_fuzz_generated_seeds}
  DEPENDS make_seed_models
  COMMENT "Writing the small seed models of fuzz_model_load")
add_custom_target(fuzz_seed_models ALL DEPENDS ${rbd_fuzz_small_models})

function(rbd_fuzzer name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE rbd::runtime rbd::schema)
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer ${rbd_fuzz_sanitizers} ${RBD_HOST_FLOAT_OPTIONS}
                         -Wall -Wextra)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
  add_dependencies(${name} fuzz_seed_models)
endfunction()
rbd_fuzzer(fuzz_model_load)
rbd_fuzzer(fuzz_predict)
target_compile_definitions(fuzz_predict PRIVATE RBD_FUZZ_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# Seeds of each harness (folders; every file in them is an input).
set(rbd_fuzz_seeds_fuzz_model_load
  ${PROJECT_SOURCE_DIR}/tests/golden/models ${PROJECT_SOURCE_DIR}/models ${rbd_fuzz_generated_seeds})
set(rbd_fuzz_seeds_fuzz_predict ${CMAKE_CURRENT_SOURCE_DIR}/seeds/fuzz_predict)
# Largest input libFuzzer may make (the load seeds are up to 716 kB).
set(rbd_fuzz_max_len_fuzz_model_load 1048576)
set(rbd_fuzz_max_len_fuzz_predict 8192)

math(EXPR rbd_fuzz_timeout "2 * ${RBD_FUZZ_SECONDS} + 300")
foreach(name fuzz_model_load fuzz_predict)
  # (a) Every committed regression input and every seed runs once, without a report.
  add_test(NAME ${name}_replay
    COMMAND ${CMAKE_COMMAND} -DMODE=replay -DPROGRAM=$<TARGET_FILE:${name}>
            "-DINPUTS=${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name};${rbd_fuzz_seeds_${name}}"
            -P ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzzer.cmake)
  # (b) A bounded fuzzing run from the seeds, on a corpus in the build tree;
  # a crash, leak, sanitizer report, timeout or failed property fails it.
  add_test(NAME ${name}_run
    COMMAND ${CMAKE_COMMAND} -DMODE=fuzz -DPROGRAM=$<TARGET_FILE:${name}>
            "-DINPUTS=${CMAKE_CURRENT_SOURCE_DIR}/regressions/${name};${rbd_fuzz_seeds_${name}}"
            -DCORPUS=${CMAKE_CURRENT_BINARY_DIR}/corpus/${name}
            -DARTIFACTS=${CMAKE_CURRENT_BINARY_DIR}/artifacts/${name}
            -DSECONDS=${RBD_FUZZ_SECONDS} -DMAX_LEN=${rbd_fuzz_max_len_${name}}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/run_fuzzer.cmake)
  set_tests_properties(${name}_replay PROPERTIES LABELS fuzz TIMEOUT 300)
  set_tests_properties(${name}_run PROPERTIES LABELS fuzz TIMEOUT ${rbd_fuzz_timeout} RUN_SERIAL TRUE)
endforeach()
