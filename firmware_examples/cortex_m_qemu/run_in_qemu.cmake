# cmake -DQEMU=qemu-system-arm "-DQEMU_ARGS=-M;mps2-an386;..." -DELF=app.elf
#       -DEXPECT_STATUS=0|1 -P run_in_qemu.cmake
# Runs a firmware image and checks both its exit status and its report: a
# passing image must say that all checks match; the deliberately wrong image
# must exit 1 because of the flipped rollout hash (not because of a fault)
# while the other checks still match.
foreach(v QEMU QEMU_ARGS ELF EXPECT_STATUS)
  if(NOT DEFINED ${v})
    message(FATAL_ERROR "run_in_qemu.cmake: ${v} is not set")
  endif()
endforeach()
execute_process(COMMAND ${QEMU} ${QEMU_ARGS} -kernel ${ELF}
  OUTPUT_VARIABLE out ERROR_VARIABLE out RESULT_VARIABLE status TIMEOUT 100)
message("${out}")
if(NOT status STREQUAL "${EXPECT_STATUS}")
  message(FATAL_ERROR "${ELF}: exit status ${status}, expected ${EXPECT_STATUS}")
endif()
if(EXPECT_STATUS EQUAL 0)
  set(required "rbd golden: all checks match")
else()
  set(required "rollout hash 0x[0-9a-f]+ expected 0x[0-9a-f]+  MISMATCH;so3 hash 0x[0-9a-f]+ expected 0x[0-9a-f]+  ok")
endif()
foreach(re IN LISTS required)
  if(NOT out MATCHES "${re}")
    message(FATAL_ERROR "${ELF}: the report lacks '${re}'")
  endif()
endforeach()
if(out MATCHES "fault")
  message(FATAL_ERROR "${ELF}: the image faulted")
endif()
