# cmake -DEMULATOR=... -DPROGRAM=golden_predict -DMODEL=... -DFRAME0=... -DFRAME1=... -DSTATES=N
#       -DEXPECTED=file -DOUT=file -P compare_dump.cmake
# Runs the golden dumper (under the cross emulator if any) and compares its
# output with the committed golden file, byte for byte.
separate_arguments(emulator UNIX_COMMAND "${EMULATOR}")
execute_process(COMMAND ${emulator} ${PROGRAM} ${MODEL} ${FRAME0} ${FRAME1} ${STATES}
  OUTPUT_FILE ${OUT} RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "golden_predict failed (${rc}): ${err}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -E compare_files ${OUT} ${EXPECTED} RESULT_VARIABLE diff)
if(NOT diff EQUAL 0)
  message(FATAL_ERROR "${OUT} differs from the golden ${EXPECTED}: this build does not reproduce the committed bits")
endif()
message(STATUS "bit-identical to ${EXPECTED}")
