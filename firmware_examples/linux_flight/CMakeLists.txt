# Linux flight example: a fixed-rate loop over the flight predictor with a
# camera interface (a directory of frames here). Runtime only, static memory.
add_library(rbd_linux_flight_objects OBJECT main.cpp camera_directory.cpp flight_clock.cpp json_line.cpp
  latency_histogram.cpp process_memory.cpp)
target_link_libraries(rbd_linux_flight_objects PRIVATE rbd::runtime)
target_compile_options(rbd_linux_flight_objects PRIVATE ${RBD_FLIGHT_COMPILE_OPTIONS} -Wno-double-promotion)
add_executable(rbd-linux-flight $<TARGET_OBJECTS:rbd_linux_flight_objects>)
target_link_libraries(rbd-linux-flight PRIVATE rbd::runtime)

if(RBD_BUILD_TESTS)
  # The shipped int8 prism model on the golden prism frames with the
  # two-frame estimator: runs here and under the cross emulator, and its
  # output is the committed JSON lines.
  string(JOIN " " rbd_flight_emulator ${CMAKE_CROSSCOMPILING_EMULATOR})
  add_test(NAME golden_linux_flight_loop
    COMMAND ${CMAKE_COMMAND} "-DEMULATOR=${rbd_flight_emulator}" -DPROGRAM=$<TARGET_FILE:rbd-linux-flight>
            -DMODEL=${PROJECT_SOURCE_DIR}/models/prism.int8.rbdm
            -DFRAMES=${PROJECT_SOURCE_DIR}/tests/golden/frames
            -DEXPECTED=${PROJECT_SOURCE_DIR}/tests/golden/expected/linux_flight.jsonl
            -DOUT=${CMAKE_CURRENT_BINARY_DIR}/linux_flight.jsonl
            -P ${CMAKE_CURRENT_SOURCE_DIR}/run_flight_test.cmake)
  set_tests_properties(golden_linux_flight_loop PROPERTIES LABELS unit)

  # The attitude filter (--estimator filter) on a real prism sequence (24
  # frames of a test trajectory, tests/golden/extract_sequence.py): every
  # line checked against the rules and the physics of a clean sequence, then
  # byte for byte against the committed lines; and the same sequence with
  # gaps of one and two bad frames. Here and under the cross emulator too.
  # After a change of models/prism.int8.rbdm the committed lines are
  # regenerated with tests/golden/regenerate.sh, which runs
  #   build/host-release/bin/rbd-linux-flight models/prism.int8.rbdm tests/golden/frames/prism_sequence \
  #     --no-wait --estimator filter --predict 10 > tests/golden/expected/linux_flight_filter.jsonl
  foreach(check golden gaps)
    if(check STREQUAL "golden")
      set(test golden_linux_flight_filter)
    else()
      set(test linux_flight_filter_gaps)
    endif()
    add_test(NAME ${test}
      COMMAND ${CMAKE_COMMAND} "-DEMULATOR=${rbd_flight_emulator}" -DPROGRAM=$<TARGET_FILE:rbd-linux-flight>
              -DMODEL=${PROJECT_SOURCE_DIR}/models/prism.int8.rbdm
              -DFRAMES=${PROJECT_SOURCE_DIR}/tests/golden/frames/prism_sequence -DCHECK=${check}
              -DEXPECTED=${PROJECT_SOURCE_DIR}/tests/golden/expected/linux_flight_filter.jsonl
              -DOUT=${CMAKE_CURRENT_BINARY_DIR}/${test}.jsonl
              -P ${CMAKE_CURRENT_SOURCE_DIR}/run_filter_test.cmake)
    set_tests_properties(${test} PROPERTIES LABELS unit)
  endforeach()

  # Every kind of bad frame, checked line by line; here and under the cross
  # emulator too.
  add_test(NAME linux_flight_faults
    COMMAND ${CMAKE_COMMAND} "-DEMULATOR=${rbd_flight_emulator}" -DPROGRAM=$<TARGET_FILE:rbd-linux-flight>
            -DMODEL=${PROJECT_SOURCE_DIR}/models/prism.int8.rbdm
            -DFRAMES=${PROJECT_SOURCE_DIR}/tests/golden/frames
            -DOUT=${CMAKE_CURRENT_BINARY_DIR}/linux_flight_faults.jsonl
            -P ${CMAKE_CURRENT_SOURCE_DIR}/run_fault_test.cmake)
  set_tests_properties(linux_flight_faults PROPERTIES LABELS unit)

  # The loop's own code references no heap, exception or RTTI symbol: the
  # runtime's check (tests/check_runtime_symbols.cmake) on an archive of its
  # objects, built with the program. Not in the sanitizer build, whose code
  # is instrumented on purpose.
  if(NOT RBD_SANITIZE)
    add_library(rbd_linux_flight_symbols STATIC $<TARGET_OBJECTS:rbd_linux_flight_objects>)
    add_dependencies(rbd-linux-flight rbd_linux_flight_symbols)
    add_test(NAME linux_flight_symbols_no_heap_no_exceptions
      COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DLIB=$<TARGET_FILE:rbd_linux_flight_symbols>
              -P ${PROJECT_SOURCE_DIR}/tests/check_runtime_symbols.cmake)
    set_tests_properties(linux_flight_symbols_no_heap_no_exceptions PROPERTIES LABELS unit)
  endif()

  # The latency histogram against exact values (plain C++, runs under the
  # cross emulator too). Built with the program, so that building
  # rbd-linux-flight builds everything its tests run.
  add_executable(rbd_linux_flight_histogram_test ${PROJECT_SOURCE_DIR}/tests/flight/latency_histogram_test.cpp
    latency_histogram.cpp)
  target_include_directories(rbd_linux_flight_histogram_test PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(rbd_linux_flight_histogram_test PRIVATE ${RBD_FLIGHT_COMPILE_OPTIONS})
  set_target_properties(rbd_linux_flight_histogram_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
  add_dependencies(rbd-linux-flight rbd_linux_flight_histogram_test)
  add_test(NAME linux_flight_latency_histogram COMMAND rbd_linux_flight_histogram_test)
  set_tests_properties(linux_flight_latency_histogram PROPERTIES LABELS unit)

  # Soak: a looped recording with one fault of each kind, compared byte for
  # byte with its replay, with constant resident memory. On the host only
  # (20,000 ticks would take minutes under emulation). 20,000 ticks in the
  # default run; one million with ctest -L soak (labels soak and long: the
  # test presets leave long out of the default run).
  # The sanitizer build checks the output only: its runtime allocates memory of its own.
  if(RBD_SANITIZE)
    set(rbd_flight_check_memory OFF)
  else()
    set(rbd_flight_check_memory ON)
  endif()
  function(rbd_flight_soak_test test ticks labels)
    add_test(NAME ${test}
      COMMAND ${CMAKE_COMMAND} -DPROGRAM=$<TARGET_FILE:rbd-linux-flight> -DCHECK_MEMORY=${rbd_flight_check_memory}
              -DMODEL=${PROJECT_SOURCE_DIR}/models/prism.int8.rbdm
              -DFRAMES=${PROJECT_SOURCE_DIR}/tests/golden/frames -DTICKS=${ticks}
              -DOUT=${CMAKE_CURRENT_BINARY_DIR}/${test}.jsonl
              -P ${CMAKE_CURRENT_SOURCE_DIR}/run_soak_test.cmake)
    set_tests_properties(${test} PROPERTIES LABELS "${labels}" TIMEOUT 1800)
  endfunction()
  if(NOT CMAKE_CROSSCOMPILING)
    rbd_flight_soak_test(linux_flight_soak_short 20000 unit)
    rbd_flight_soak_test(linux_flight_soak 1000000 "soak;long")
  endif()
endif()
