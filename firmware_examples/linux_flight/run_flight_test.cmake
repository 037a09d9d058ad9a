# Builds a camera directory from the golden prism frames (frame 0, frame 1,
# frame 0, frame 1: three ticks), runs the loop with the two-frame estimator
# and compares its JSON lines with the committed ones byte for byte.
set(dir ${OUT}.frames)
file(REMOVE_RECURSE ${dir})
file(MAKE_DIRECTORY ${dir})
foreach(pair "0;prism_frame0" "1;prism_frame1" "2;prism_frame0" "3;prism_frame1")
  list(GET pair 0 i)
  list(GET pair 1 name)
  configure_file(${FRAMES}/${name}.rgb ${dir}/frame_0000${i}.rgb COPYONLY)
endforeach()
separate_arguments(emulator UNIX_COMMAND "${EMULATOR}")
execute_process(COMMAND ${emulator} ${PROGRAM} ${MODEL} ${dir} --estimator two-frame --predict 10 --no-wait
  OUTPUT_FILE ${OUT} RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "rbd-linux-flight failed (${rc}): ${err}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files ${OUT} ${EXPECTED} RESULT_VARIABLE diff)
if(NOT diff EQUAL 0)
  message(FATAL_ERROR "${OUT} differs from ${EXPECTED}")
endif()
