# The flight loop under injected faults (CTest linux_flight_faults).
#
# Builds a recording from the golden prism frames A and B with every kind of
# bad frame, runs the loop on it with the two-frame estimator (--no-wait,
# simulated clock, 1 Hz) and checks every line against the rules of
# README.md. Nothing here depends on the model's numbers: the estimates are
# compared with the loop's own output on a clean recording, and dead-reckoned
# attitudes with the predictions of the last estimate.
#
#   cmake -DEMULATOR=... -DPROGRAM=rbd-linux-flight -DMODEL=... -DFRAMES=dir
#         -DOUT=prefix -P run_fault_test.cmake
cmake_minimum_required(VERSION 3.20)
include(${CMAKE_CURRENT_LIST_DIR}/flight_test_common.cmake)

set(frame_a ${FRAMES}/prism_frame0.rgb)
set(frame_b ${FRAMES}/prism_frame1.rgb)
set(period_us 1000000)  # --rate 1
set(predict 10)

# Frame i of the recording is entry i (flight_test_common.cmake). Delays:
# 1500000 us is late; 500000 is slow but in time; 999999 is in time, but the
# tick's work after it (two network passes) makes the tick overrun.
set(recording
  short missing A B A              # faults before the first state; estimates from tick 3
  missing B A                      # a missing frame, re-acquired at the second good frame
  short B A                        # a truncated frame
  long B A                         # an over-long frame
  dir B A                          # an unreadable frame (a directory)
  B@1500000 A B                    # a late frame
  A@500000 B@999999                # a slow frame in time, a frame in time whose tick overruns
  missing missing A B              # a gap of two (shorter than --max-missing 3)
  A@junk B@1500000 missing A B)    # three faults in a row: a bad .delay_us, late, missing
# ... and the end of the recording: frames 31, 32, 33 missing.

function(expected_fault entry out_var)
  set(fault "")
  if(entry STREQUAL "missing")
    set(fault missing)
  elseif(entry STREQUAL "short" OR entry STREQUAL "long")
    set(fault wrong_size)
  elseif(entry STREQUAL "dir")
    set(fault unreadable)
  elseif(entry MATCHES "@(.*)$")
    set(delay_us "${CMAKE_MATCH_1}")
    if(NOT delay_us MATCHES "^[0-9]+$")
      set(fault unreadable)
    elseif(delay_us GREATER period_us)
      set(fault late)
    endif()
  endif()
  set(${out_var} "${fault}" PARENT_SCOPE)
endfunction()

# The reference: the loop on the clean recording A, B, A gives the estimate
# of the pair (A, B) at tick 1 and of (B, A) at tick 2.
set(clean_dir ${OUT}.clean)
flight_make_recording(${clean_dir} ${frame_a} ${frame_b} A B A)
flight_run(${OUT}.clean.jsonl err ${clean_dir} --estimator two-frame --predict ${predict} --no-wait --rate 1)
file(STRINGS ${OUT}.clean.jsonl clean_lines)
list(LENGTH clean_lines n)
if(NOT n EQUAL 2)
  message(FATAL_ERROR "the clean recording A, B, A gave ${n} lines, not 2")
endif()
list(GET clean_lines 0 line)
flight_without_tick(reference_AB "${line}")
list(GET clean_lines 1 line)
flight_without_tick(reference_BA "${line}")
if(reference_AB STREQUAL reference_BA OR NOT reference_AB MATCHES "^\\{\"status\": \"ok\", \"q\": ")
  message(FATAL_ERROR "unexpected clean lines: ${clean_lines}")
endif()

# The faulty recording.
set(dir ${OUT}.frames)
flight_make_recording(${dir} ${frame_a} ${frame_b} ${recording})
flight_run(${OUT} err ${dir} --estimator two-frame --predict ${predict} --no-wait --rate 1 --summary)
file(STRINGS ${OUT} lines)

# What each tick must publish, from the rules: an estimate from two
# consecutive good frames; otherwise dead reckoning (with the frame's fault,
# or "reacquiring" for a good frame after a bad one) once a state exists, a
# line with the fault alone before, and nothing for a good frame without
# state and without a good frame before it.
set(expected_ticks "")
set(prev_good FALSE)
set(prev_content "")
set(have_state FALSE)
set(age 0)
set(tick 0)
set(expected_overruns 0)
foreach(kind missing wrong_size unreadable late reacquiring)
  set(expected_${kind} 0)
endforeach()
foreach(entry IN LISTS recording)
  expected_fault(${entry} fault)
  string(SUBSTRING "${entry}" 0 1 content)
  set(good FALSE)
  if(fault STREQUAL "" AND content MATCHES "^[AB]$")
    set(good TRUE)
  endif()
  if(fault STREQUAL "late" OR entry MATCHES "@999999$")
    math(EXPR expected_overruns "${expected_overruns} + 1")
  endif()
  if(good AND prev_good)
    list(APPEND expected_ticks ${tick})
    set(expect_${tick} "estimate;${prev_content}${content}")
    set(have_state TRUE)
    set(age 0)
  elseif(NOT good OR have_state)
    if(good)
      set(fault reacquiring)
    endif()
    math(EXPR expected_${fault} "${expected_${fault}} + 1")
    list(APPEND expected_ticks ${tick})
    if(have_state)
      math(EXPR age "${age} + 1")
      set(expect_${tick} "dead_reckoning;${fault};${age}")
    else()
      set(expect_${tick} "no_state;${fault}")
    endif()
  endif()
  set(prev_good ${good})
  if(good)
    set(prev_content ${content})
  endif()
  math(EXPR tick "${tick} + 1")
endforeach()

# Every line: its tick, its mode, fault and age, and its numbers.
set(ticks "")
set(last_estimate "")
set(previous_line "")
set(dead_reckoned 0)
foreach(line IN LISTS lines)
  flight_field(t "${line}" tick)
  flight_field(status "${line}" status)
  flight_field(mode "${line}" mode)
  flight_field(fault "${line}" fault)
  flight_field(age "${line}" age)
  list(APPEND ticks ${t})
  if(NOT DEFINED expect_${t})
    message(FATAL_ERROR "tick ${t} must publish no line: ${line}")
  endif()
  set(expect ${expect_${t}})
  list(GET expect 0 expected_mode)
  if(NOT status STREQUAL "ok")
    message(FATAL_ERROR "tick ${t}: status ${status}, not ok: ${line}")
  endif()
  if(expected_mode STREQUAL "estimate")
    list(GET expect 1 pair)
    flight_without_tick(rest "${line}")
    if(NOT rest STREQUAL "${reference_${pair}}")
      message(FATAL_ERROR "tick ${t}: not the clean estimate of the frames ${pair}:\n${line}\n${reference_${pair}}")
    endif()
    set(last_estimate "${line}")
  elseif(expected_mode STREQUAL "no_state")
    list(GET expect 1 expected_fault)
    if(NOT line STREQUAL "{\"tick\": ${t}, \"status\": \"ok\", \"mode\": \"no_state\", \"fault\": \"${expected_fault}\"}")
      message(FATAL_ERROR "tick ${t}: expected a line with the fault ${expected_fault} and no state: ${line}")
    endif()
  else()
    list(GET expect 1 expected_fault)
    list(GET expect 2 expected_age)
    if(NOT mode STREQUAL "dead_reckoning" OR NOT fault STREQUAL expected_fault OR NOT age STREQUAL expected_age)
      message(FATAL_ERROR "tick ${t}: expected dead reckoning, fault ${expected_fault}, age ${expected_age}: ${line}")
    endif()
    # Dead reckoning is the rollout of the last estimate: after `age`
    # periods its attitude is that estimate's predicted_q[age - 1], and its
    # own predictions continue that estimate's.
    flight_q(q "${line}")
    flight_predicted(predicted "${line}")
    flight_predicted(estimate_predicted "${last_estimate}")
    math(EXPR k "${age} - 1")
    list(GET estimate_predicted ${k} q_expected)
    if(NOT q STREQUAL q_expected)
      message(FATAL_ERROR "tick ${t}: dead-reckoned q [${q}] is not predicted_q[${k}] [${q_expected}] of the estimate:\n${last_estimate}")
    endif()
    math(EXPR last "${predict} - 1 - ${age}")
    foreach(j RANGE 0 ${last})
      math(EXPR e "${j} + ${age}")
      list(GET predicted ${j} p)
      list(GET estimate_predicted ${e} p_expected)
      if(NOT p STREQUAL p_expected)
        message(FATAL_ERROR "tick ${t}: predicted_q[${j}] [${p}] is not the estimate's predicted_q[${e}] [${p_expected}]")
      endif()
    endforeach()
    # ... and it continues the line before it (estimate or dead reckoning).
    flight_predicted(previous_predicted "${previous_line}")
    list(GET previous_predicted 0 p)
    if(NOT q STREQUAL p)
      message(FATAL_ERROR "tick ${t}: q [${q}] does not continue predicted_q[0] [${p}] of the line before")
    endif()
    if(NOT line MATCHES "\"omega\": \\[[^]]*\\], \"pi\": \\[[^]]*\\], \"predicted_q\": ")
      message(FATAL_ERROR "tick ${t}: no omega and pi: ${line}")
    endif()
    math(EXPR dead_reckoned "${dead_reckoned} + 1")
  endif()
  set(previous_line "${line}")
endforeach()
if(NOT ticks STREQUAL expected_ticks)
  message(FATAL_ERROR "lines of the ticks\n  ${ticks}\nexpected\n  ${expected_ticks}")
endif()
if(dead_reckoned LESS 10)
  message(FATAL_ERROR "only ${dead_reckoned} dead-reckoned lines checked")
endif()

# The summary: faults, overruns (the late ticks wait until their deadline;
# the tick of the 999999 us frame ends after it) and the tick latency.
flight_summary("${err}" summary)
list(LENGTH lines n_lines)
list(LENGTH recording n_ticks)
set(checks "ticks=${n_ticks}" "lines=${n_lines}" "runtime_errors=0" "overruns=${expected_overruns}"
  "period_ns=1000000000" "dead_reckoned=${dead_reckoned}")
foreach(kind missing wrong_size unreadable late reacquiring)
  list(APPEND checks "faults.${kind}=${expected_${kind}}")
endforeach()
flight_check_summary("${summary}" ${checks})
flight_field(max "${summary}" summary tick_latency_ns max)
flight_field(p99 "${summary}" summary tick_latency_ns p99)
if(max LESS 1000000000 OR p99 GREATER max OR p99 LESS 1)
  message(FATAL_ERROR "tick latency max ${max} ns (at least the period expected) and p99 ${p99} ns: ${summary}")
endif()

# The end of the recording: --max-missing K ends it at K consecutive missing
# frames; --ticks N after N ticks.
function(check_last_tick expected_last)
  flight_run(${OUT}.end ignored ${dir} --estimator two-frame --predict 1 --no-wait --rate 1 ${ARGN})
  file(STRINGS ${OUT}.end end_lines)
  list(GET end_lines -1 end_line)
  flight_field(t "${end_line}" tick)
  if(NOT t STREQUAL expected_last)
    message(FATAL_ERROR "with ${ARGN} the last line is of tick ${t}, expected ${expected_last}")
  endif()
endfunction()
list(GET expected_ticks -1 last_tick)
check_last_tick(${last_tick} --max-missing 3)
check_last_tick(21 --max-missing 2)   # the gap at frames 22, 23 ends it
check_last_tick(9 --ticks 10)
# --max-missing 1 ends the recording at frame 1, before any good frame: an
# error, after tick 0's line.
separate_arguments(emulator UNIX_COMMAND "${EMULATOR}")
execute_process(COMMAND ${emulator} ${PROGRAM} ${MODEL} ${dir} --estimator two-frame --no-wait --max-missing 1
  OUTPUT_VARIABLE out ERROR_VARIABLE err RESULT_VARIABLE rc)
if(NOT rc EQUAL 1 OR NOT err MATCHES "no frame could be read" OR
   NOT out STREQUAL "{\"tick\": 0, \"status\": \"ok\", \"mode\": \"no_state\", \"fault\": \"wrong_size\"}\n")
  message(FATAL_ERROR "--max-missing 1: exit ${rc}, stdout '${out}', stderr '${err}'")
endif()
message(STATUS "${n_lines} lines checked (${dead_reckoned} dead-reckoned), ${expected_overruns} overruns: ${summary}")
