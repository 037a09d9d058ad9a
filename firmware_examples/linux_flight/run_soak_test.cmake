# The flight loop's soak test (CTest linux_flight_soak_short, label unit, and
# linux_flight_soak, labels soak and long).
#
# A 20-frame recording with one fault of each kind runs TICKS ticks of the
# two-frame estimator with --loop-recording --no-wait (simulated clock,
# 1 Hz) and --summary. Checks:
#   - the whole output, byte for byte, is that of a plain replay of the
#     recording (no looping) followed, period after period, by the same
#     lines with their tick numbers moved on;
#   - the summary counts exactly the injected faults, no runtime error, and
#     one overrun per late frame;
#   - resident memory is constant: anonymous memory (heap, static data,
#     stack) does not change at all from tick 0 to the end. The whole
#     resident set also counts the pages of the program's and the C
#     library's code, which the kernel maps on first use in blocks of up to
#     64 KiB (fault-around) depending on the page cache: it may grow by a
#     few such blocks, less than 256 KiB.
#
#   cmake -DEMULATOR=... -DPROGRAM=rbd-linux-flight -DMODEL=... -DFRAMES=dir
#         -DOUT=prefix -DTICKS=n [-DCHECK_MEMORY=OFF] -P run_soak_test.cmake
# (CHECK_MEMORY=OFF in the sanitizer build, whose runtime allocates memory of
# its own.)
cmake_minimum_required(VERSION 3.20)
include(${CMAKE_CURRENT_LIST_DIR}/flight_test_common.cmake)

set(recording
  A B A B missing B A short A B long B A dir A B A@1500000 B A@500000 B)
list(LENGTH recording period)
math(EXPR periods "${TICKS} / ${period}")
math(EXPR whole "${periods} * ${period}")
if(NOT whole EQUAL TICKS OR periods LESS 2)
  message(FATAL_ERROR "TICKS (${TICKS}) must be a multiple of ${period}, at least twice")
endif()
set(dir ${OUT}.frames)
flight_make_recording(${dir} ${FRAMES}/prism_frame0.rgb ${FRAMES}/prism_frame1.rgb ${recording})

# The replay: ticks 1 to 19 (tick 0 has one frame and no state: no line).
flight_run(${OUT}.replay.jsonl ignored ${dir} --estimator two-frame --predict 1 --no-wait --rate 1)
file(READ ${OUT}.replay.jsonl replay)
file(STRINGS ${OUT}.replay.jsonl replay_lines)
list(LENGTH replay_lines n)
math(EXPR expected_n "${period} - 1")
if(NOT n EQUAL expected_n)
  message(FATAL_ERROR "the replay has ${n} lines, expected ${expected_n}")
endif()
# After the first pass, tick k * 20 has the last frame (B) before frame 0
# (A): its line is the estimate of the pair (B, A), that of the replay's
# tick 2 (frames 1 and 2). Then ticks k * 20 + 1 ... repeat the replay's.
list(GET replay_lines 1 wrap_line)
flight_field(mode "${wrap_line}" mode)
if(NOT mode STREQUAL "" OR NOT wrap_line MATCHES "^\\{\"tick\": 2, \"status\": \"ok\", \"q\"")
  message(FATAL_ERROR "the replay's tick 2 is not an estimate: ${wrap_line}")
endif()
set(rests "")
foreach(line IN LISTS wrap_line replay_lines)
  string(REGEX REPLACE "^\\{\"tick\": [0-9]+, " "" rest "${line}")
  list(APPEND rests "${rest}")
endforeach()

# The looped run.
flight_run(${OUT} err ${dir} --estimator two-frame --predict 1 --no-wait --rate 1 --loop-recording --ticks ${TICKS} --summary)
flight_summary("${err}" summary)

# Byte for byte, one pass of the recording (20 lines) at a time.
file(SIZE ${OUT} size)
string(LENGTH "${replay}" offset)
file(READ ${OUT} head LIMIT ${offset})
if(NOT head STREQUAL replay)
  message(FATAL_ERROR "the first pass differs from the replay:\n${head}\nreplay:\n${replay}")
endif()
set(tick ${period})
foreach(k RANGE 1 ${periods})
  if(k EQUAL periods)
    break()
  endif()
  set(expected "")
  foreach(rest IN LISTS rests)
    string(APPEND expected "{\"tick\": ${tick}, ${rest}\n")
    math(EXPR tick "${tick} + 1")
  endforeach()
  string(LENGTH "${expected}" length)
  file(READ ${OUT} actual OFFSET ${offset} LIMIT ${length})
  if(NOT actual STREQUAL expected)
    message(FATAL_ERROR "pass ${k} of the recording (from byte ${offset}) is not the replay's:\n${actual}\nexpected:\n${expected}")
  endif()
  math(EXPR offset "${offset} + ${length}")
endforeach()
if(NOT offset EQUAL size)
  message(FATAL_ERROR "${size} bytes of output, expected ${offset}")
endif()

# The summary: the injected faults, times the passes; nothing else.
math(EXPR lines "${TICKS} - 1")
set(checks "ticks=${TICKS}" "lines=${lines}" "runtime_errors=0" "no_state=0" "overruns=${periods}"
  "faults.missing=${periods}" "faults.wrong_size=${periods}*2" "faults.unreadable=${periods}"
  "faults.late=${periods}" "faults.reacquiring=${periods}*5")
flight_check_summary("${summary}" ${checks})
flight_field(anon_first "${summary}" summary anon_kib first)
flight_field(anon_last "${summary}" summary anon_kib last)
flight_field(rss_first "${summary}" summary rss_kib first)
flight_field(rss_hwm "${summary}" summary rss_kib hwm)
math(EXPR rss_growth "${rss_hwm} - ${rss_first}")
if(NOT DEFINED CHECK_MEMORY OR CHECK_MEMORY)
  if(anon_first LESS 1 OR NOT anon_last EQUAL anon_first OR rss_first LESS 1 OR rss_growth GREATER_EQUAL 256)
    message(FATAL_ERROR "resident memory not constant: ${summary}")
  endif()
else()
  message(STATUS "resident memory not checked (CHECK_MEMORY=OFF)")
endif()

flight_field(wall_ns "${summary}" summary wall_ns)
math(EXPR ticks_per_s "${TICKS} * 1000000000 / ${wall_ns}")
math(EXPR wall_ms "${wall_ns} / 1000000")
message(STATUS "${TICKS} ticks in ${wall_ms} ms (${ticks_per_s} ticks/s), ${size} bytes checked; "
  "anonymous memory ${anon_first} KiB at tick 0 and ${anon_last} KiB at the end, resident ${rss_first} KiB "
  "at tick 0 and at most ${rss_hwm} KiB: ${summary}")
file(REMOVE ${OUT})
