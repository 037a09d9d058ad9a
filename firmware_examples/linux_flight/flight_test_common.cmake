# Helpers of the flight loop's test scripts (run_fault_test.cmake,
# run_soak_test.cmake): recordings with injected faults, runs of the loop
# (under EMULATOR in a cross build) and the fields of its JSON lines.

# flight_make_recording(DIR FRAME_A FRAME_B ENTRY...) fills DIR with one
# frame per entry, frame i from entry i:
#   A, B          the golden frames FRAME_A and FRAME_B
#   A@US, B@US    the same with frame_NNNNN.delay_us holding US (delivery in
#                 US microseconds; US may be any text: a bad delay file)
#   missing       no file
#   short         one byte less than a frame (a truncated frame)
#   long          frame A and one byte more (an over-long frame)
#   dir           a directory named like the frame (open works, read fails)
function(flight_make_recording dir frame_a frame_b)
  file(REMOVE_RECURSE ${dir})
  file(MAKE_DIRECTORY ${dir})
  file(SIZE ${frame_a} frame_bytes)
  set(i 0)
  foreach(entry IN LISTS ARGN)
    string(LENGTH "${i}" digits)
    if(digits LESS 5)
      math(EXPR pad "5 - ${digits}")
      string(REPEAT "0" ${pad} zeros)
    else()
      set(zeros "")
    endif()
    set(base ${dir}/frame_${zeros}${i})
    if(entry MATCHES "^([AB])(@(.*))?$")
      if(CMAKE_MATCH_1 STREQUAL "A")
        configure_file(${frame_a} ${base}.rgb COPYONLY)
      else()
        configure_file(${frame_b} ${base}.rgb COPYONLY)
      endif()
      if(CMAKE_MATCH_2)
        file(WRITE ${base}.delay_us "${CMAKE_MATCH_3}\n")
      endif()
    elseif(entry STREQUAL "short")
      math(EXPR n "${frame_bytes} - 1")
      string(REPEAT "x" ${n} text)
      file(WRITE ${base}.rgb "${text}")
    elseif(entry STREQUAL "long")
      configure_file(${frame_a} ${base}.rgb COPYONLY)
      file(APPEND ${base}.rgb "x")
    elseif(entry STREQUAL "dir")
      file(MAKE_DIRECTORY ${base}.rgb)
    elseif(NOT entry STREQUAL "missing")
      message(FATAL_ERROR "unknown recording entry '${entry}'")
    endif()
    math(EXPR i "${i} + 1")
  endforeach()
endfunction()

# flight_run(OUT_FILE ERR_VAR DIR ARG...) runs the loop on DIR (stdout to
# OUT_FILE, stderr into ERR_VAR) and fails the test unless it exits with 0.
function(flight_run out_file err_var dir)
  separate_arguments(emulator UNIX_COMMAND "${EMULATOR}")
  execute_process(COMMAND ${emulator} ${PROGRAM} ${MODEL} ${dir} ${ARGN}
    OUTPUT_FILE ${out_file} ERROR_VARIABLE err RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "rbd-linux-flight ${dir} ${ARGN} failed (${rc}): ${err}")
  endif()
  set(${err_var} "${err}" PARENT_SCOPE)
endfunction()

# The --summary line of a run's stderr.
function(flight_summary err out_var)
  if(NOT err MATCHES "(\\{\"summary\": [^\n]*\\})")
    message(FATAL_ERROR "no summary line on stderr: ${err}")
  endif()
  set(${out_var} "${CMAKE_MATCH_1}" PARENT_SCOPE)
endfunction()

# A field of a JSON line or object ("" when absent), e.g.
# flight_field(v "${line}" tick), flight_field(v "${summary}" summary faults late).
function(flight_field out_var json)
  string(JSON value ERROR_VARIABLE error GET "${json}" ${ARGN})
  if(error)
    set(value "")
  endif()
  set(${out_var} "${value}" PARENT_SCOPE)
endfunction()

# The text of a line after its tick: lines of the same state compare equal.
function(flight_without_tick out_var line)
  string(REGEX REPLACE "^\\{\"tick\": [0-9]+, " "{" rest "${line}")
  set(${out_var} "${rest}" PARENT_SCOPE)
endfunction()

# The attitude "q" of a line, as printed ("" when absent).
function(flight_q out_var line)
  set(q "")
  if(line MATCHES "\"q\": \\[([-+0-9.e, ]*)\\]")
    set(q "${CMAKE_MATCH_1}")
  endif()
  set(${out_var} "${q}" PARENT_SCOPE)
endfunction()

# The predicted attitudes of a line as a list, each as printed.
function(flight_predicted out_var line)
  set(list "")
  if(line MATCHES "\"predicted_q\": \\[\\[([-+0-9.e, ]*(\\], \\[[-+0-9.e, ]*)*)\\]\\]")
    string(REPLACE "], [" ";" list "${CMAKE_MATCH_1}")
  endif()
  set(${out_var} "${list}" PARENT_SCOPE)
endfunction()

# flight_check_summary(SUMMARY CHECK...): each CHECK is FIELD.PATH=EXPR; the
# summary line's field must equal the integer expression.
function(flight_check_summary summary)
  foreach(check IN LISTS ARGN)
    string(REGEX MATCH "^([^=]+)=(.*)$" _ "${check}")
    math(EXPR value_expected "${CMAKE_MATCH_2}")
    string(REPLACE "." ";" path "${CMAKE_MATCH_1}")
    flight_field(value "${summary}" summary ${path})
    if(NOT value STREQUAL value_expected)
      message(FATAL_ERROR "summary ${CMAKE_MATCH_1} is ${value}, expected ${value_expected}: ${summary}")
    endif()
  endforeach()
endfunction()
