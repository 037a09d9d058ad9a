# libFuzzer harnesses of the flight runtime (RBD_FUZZ=ON, clang; README.md).
# The runtime library is instrumented for coverage and built with
# AddressSanitizer and UndefinedBehaviorSanitizer (no recovery: the first
# report is a crash); the harnesses link libFuzzer's main. With
# RBD_FUZZ_COVERAGE=ON (preset fuzz-coverage) the same harnesses are built
# with clang's source-based coverage instead of the sanitizers, for the
# coverage report of scripts/fuzz-campaign.sh --coverage; no tests then.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "rbd: RBD_FUZZ needs clang (libFuzzer), e.g. cmake --preset fuzz (clang++-14)")
endif()

set(RBD_FUZZ_SECONDS 60 CACHE STRING "Length in seconds of each bounded fuzzing run (ctest -L fuzz)")
option(RBD_FUZZ_COVERAGE "Build the fuzz harnesses with source-based coverage instead of the sanitizers" OFF)

if(RBD_FUZZ_COVERAGE)
  set(rbd_fuzz_instrumentation -fprofile-instr-generate -fcoverage-mapping)
  set(rbd_fuzz_runtime_link -fprofile-instr-generate)
else()
  set(rbd_fuzz_instrumentation -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  set(rbd_fuzz_runtime_link -fsanitize=address,undefined)
endif()
target_compile_options(rbd_runtime PRIVATE -fsanitize=fuzzer-no-link ${rbd_fuzz_instrumentation})
# Everything that links the instrumented runtime needs the same runtimes.
target_link_options(rbd_runtime INTERFACE -fsanitize=fuzzer-no-link ${rbd_fuzz_runtime_link})

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)

# Tiny valid models (tiny_models.h: two geometries, every layer kind,
# float32 and int8, with and without a decoder), written at build time as
# seeds of the model harnesses.
add_executable(make_seed_models make_seed_models.cpp)
target_link_libraries(make_seed_models PRIVATE rbd::runtime rbd::schema)
target_compile_options(make_seed_models PRIVATE ${rbd_fuzz_instrumentation} ${RBD_HOST_FLOAT_OPTIONS})
set(rbd_fuzz_generated_seeds ${CMAKE_CURRENT_BINARY_DIR}/seeds/models)
set(rbd_fuzz_tiny_models)
foreach(geometry small mini)
  foreach(kind f32 f32.nodecoder int8 int8.nodecoder)
    list(APPEND rbd_fuzz_tiny_models ${rbd_fuzz_generated_seeds}/${geometry}.${kind}.rbdm)
  endforeach()
endforeach()
add_custom_command(OUTPUT ${rbd_fuzz_tiny_models}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${rbd_fuzz_generated_seeds}
  COMMAND make_seed_models ${rbd_fuzz_generated_seeds}
  DEPENDS make_seed_models
  COMMENT "Writing the tiny seed models of the model harnesses")
add_custom_target(fuzz_seed_models ALL DEPENDS ${rbd_fuzz_tiny_models})

set(rbd_fuzz_harnesses fuzz_model_load fuzz_model_run fuzz_predict)
foreach(name IN LISTS rbd_fuzz_harnesses)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE rbd::runtime rbd::schema)
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer ${rbd_fuzz_instrumentation} ${RBD_HOST_FLOAT_OPTIONS}
                         -Wall -Wextra)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer ${rbd_fuzz_runtime_link})
  add_dependencies(${name} fuzz_seed_models)
endforeach()
if(RBD_FUZZ_COVERAGE)
  return()
endif()

# What each harness starts from (folders; every file in them is an input):
# the committed, minimised corpus (corpus/<harness>/), its regression inputs
# and the generated seeds. The model harnesses also replay the committed
# paper-size models and each other's regression inputs; those models are
# not fuzzed (hundreds of kB each: a few executions per second).
set(rbd_fuzz_src ${CMAKE_CURRENT_SOURCE_DIR})
set(rbd_fuzz_model_regressions ${rbd_fuzz_src}/regressions/fuzz_model_load ${rbd_fuzz_src}/regressions/fuzz_model_run)
set(rbd_fuzz_big_models ${PROJECT_SOURCE_DIR}/tests/golden/models ${PROJECT_SOURCE_DIR}/models)
set(rbd_fuzz_start_fuzz_model_load ${rbd_fuzz_src}/corpus/fuzz_model_load ${rbd_fuzz_model_regressions}
    ${rbd_fuzz_generated_seeds})
# The run corpus holds the inputs that add to the load corpus (./rbd fuzz --merge).
set(rbd_fuzz_start_fuzz_model_run ${rbd_fuzz_src}/corpus/fuzz_model_run ${rbd_fuzz_start_fuzz_model_load})
foreach(name fuzz_model_load fuzz_model_run)
  set(rbd_fuzz_replay_${name} ${rbd_fuzz_start_${name}} ${rbd_fuzz_big_models})
  set(rbd_fuzz_dict_${name} ${rbd_fuzz_src}/model.dict)
  set(rbd_fuzz_max_len_${name} 16384)
endforeach()
set(rbd_fuzz_start_fuzz_predict ${rbd_fuzz_src}/corpus/fuzz_predict ${rbd_fuzz_src}/regressions/fuzz_predict
    ${rbd_fuzz_src}/seeds/fuzz_predict)
set(rbd_fuzz_replay_fuzz_predict ${rbd_fuzz_start_fuzz_predict})
set(rbd_fuzz_dict_fuzz_predict ${rbd_fuzz_src}/predict.dict)
set(rbd_fuzz_max_len_fuzz_predict 1024)

math(EXPR rbd_fuzz_timeout "2 * ${RBD_FUZZ_SECONDS} + 300")
foreach(name IN LISTS rbd_fuzz_harnesses)
  # (a) Every committed corpus entry, regression input and seed runs once, without a report.
  add_test(NAME ${name}_replay
    COMMAND ${CMAKE_COMMAND} -DMODE=replay -DPROGRAM=$<TARGET_FILE:${name}>
            "-DINPUTS=${rbd_fuzz_replay_${name}}"
            -P ${rbd_fuzz_src}/run_fuzzer.cmake)
  # (b) A bounded fuzzing run from the corpus, on a copy in the build tree;
  # a crash, leak, sanitizer report, timeout or failed property fails it.
  add_test(NAME ${name}_run
    COMMAND ${CMAKE_COMMAND} -DMODE=fuzz -DPROGRAM=$<TARGET_FILE:${name}>
            "-DINPUTS=${rbd_fuzz_start_${name}}"
            -DCORPUS=${CMAKE_CURRENT_BINARY_DIR}/corpus/${name}
            -DARTIFACTS=${CMAKE_CURRENT_BINARY_DIR}/artifacts/${name}
            -DDICT=${rbd_fuzz_dict_${name}}
            -DSECONDS=${RBD_FUZZ_SECONDS} -DMAX_LEN=${rbd_fuzz_max_len_${name}}
            -P ${rbd_fuzz_src}/run_fuzzer.cmake)
  set_tests_properties(${name}_replay PROPERTIES LABELS fuzz TIMEOUT 300)
  set_tests_properties(${name}_run PROPERTIES LABELS fuzz TIMEOUT ${rbd_fuzz_timeout} RUN_SERIAL TRUE)
endforeach()
