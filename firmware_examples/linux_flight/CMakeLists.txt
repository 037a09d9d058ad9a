# Linux flight example: a fixed-rate loop over the flight predictor with a
# camera interface (a directory of frames here). Runtime only, static memory.
add_executable(rbd-linux-flight main.cpp camera_directory.cpp)
target_link_libraries(rbd-linux-flight PRIVATE rbd::runtime)
target_compile_options(rbd-linux-flight PRIVATE ${RBD_FLIGHT_COMPILE_OPTIONS} -Wno-double-promotion)

if(RBD_BUILD_TESTS)
  # The shipped int8 prism model on the golden prism frames: runs here and
  # under the cross emulator, and its output is the committed JSON lines.
  string(JOIN " " rbd_flight_emulator ${CMAKE_CROSSCOMPILING_EMULATOR})
  add_test(NAME golden_linux_flight_loop
    COMMAND ${CMAKE_COMMAND} "-DEMULATOR=${rbd_flight_emulator}" -DPROGRAM=$<TARGET_FILE:rbd-linux-flight>
            -DMODEL=${PROJECT_SOURCE_DIR}/models/prism.int8.rbdm
            -DFRAMES=${PROJECT_SOURCE_DIR}/tests/golden/frames
            -DEXPECTED=${PROJECT_SOURCE_DIR}/tests/golden/expected/linux_flight.jsonl
            -DOUT=${CMAKE_CURRENT_BINARY_DIR}/linux_flight.jsonl
            -P ${CMAKE_CURRENT_SOURCE_DIR}/run_flight_test.cmake)
  set_tests_properties(golden_linux_flight_loop PROPERTIES LABELS unit)
endif()
