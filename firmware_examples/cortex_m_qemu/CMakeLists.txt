# Bare-metal golden checks for the MPS2 boards under QEMU (Cortex-M4F on
# mps2-an386, Cortex-M3 on mps2-an385): startup code, linker script and
# semihosting console of board/mps2, the application of app/, the runtime,
# and nothing of the C library but what the checks reach (string functions,
# libgcc's helpers, on the M3 newlib's sqrtf).
set(RBD_QEMU_MACHINE "" CACHE STRING "QEMU machine that runs the firmware (mps2-an386, mps2-an385)")
set(RBD_QEMU_CPU "${RBD_ARM_CPU}" CACHE STRING "QEMU CPU that runs the firmware (cortex-m4, cortex-m3)")
set(RBD_FIRMWARE_TARGET_NAME "${RBD_ARM_CPU}" CACHE STRING "CPU name the firmware prints")
if(NOT RBD_QEMU_MACHINE OR NOT RBD_QEMU_CPU)
  message(FATAL_ERROR "rbd: set RBD_QEMU_MACHINE and RBD_QEMU_CPU (the cortex-m4f and cortex-m3 presets do)")
endif()

enable_language(ASM)
set(board_dir ${CMAKE_CURRENT_SOURCE_DIR}/board/mps2)
set(linker_script ${board_dir}/mps2.ld)

set_source_files_properties(${board_dir}/startup.cpp PROPERTIES COMPILE_OPTIONS -fno-tree-loop-distribute-patterns)

# One image per variant: the real one, and one that must fail (it flips an
# expected hash), which proves that a mismatch reaches the exit status.
# The model check's inputs (tests/golden) and the hash the host computed of
# its dump (tests/golden/regenerate.sh writes it).
set(golden_dir ${PROJECT_SOURCE_DIR}/tests/golden)
file(READ ${golden_dir}/expected/test.int8.30.fnv model_dump_fnv)
string(STRIP "${model_dump_fnv}" model_dump_fnv)
set_source_files_properties(app/model_data.S PROPERTIES
  COMPILE_DEFINITIONS "RBD_MODEL_FILE=${golden_dir}/models/test.int8.rbdm;RBD_FRAME0_FILE=${golden_dir}/frames/frame0.rgb;RBD_FRAME1_FILE=${golden_dir}/frames/frame1.rgb"
  OBJECT_DEPENDS "${golden_dir}/models/test.int8.rbdm;${golden_dir}/frames/frame0.rgb;${golden_dir}/frames/frame1.rgb")
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${golden_dir}/expected/test.int8.30.fnv)

# The kernel self-check (app/kernel_check.cpp) calls the runtime's internal
# kernel interface (runtime/src/kernels/reference.h).
set_source_files_properties(app/kernel_check.cpp PROPERTIES INCLUDE_DIRECTORIES ${PROJECT_SOURCE_DIR}/runtime/src)

function(rbd_firmware_image name)
  add_executable(${name}
    app/main.cpp
    app/kernel_check.cpp
    app/model_check.cpp
    app/model_data.S
    ${board_dir}/startup.cpp
    ${board_dir}/semihosting_console.cpp)
  set_target_properties(${name} PROPERTIES SUFFIX .elf)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests
                             ${PROJECT_SOURCE_DIR}/tools)
  target_compile_definitions(${name} PRIVATE RBD_FIRMWARE_TARGET="${RBD_FIRMWARE_TARGET_NAME}"
                             RBD_MODEL_DUMP_FNV=${model_dump_fnv}ull ${ARGN})
  target_compile_options(${name} PRIVATE "$<$<COMPILE_LANGUAGE:CXX>:${RBD_FLIGHT_COMPILE_OPTIONS};-fno-threadsafe-statics>")
  target_link_libraries(${name} PRIVATE rbd::runtime rbd::schema)
  # No C library start-up files and no default libraries: only what is named
  # here is linked, and the symbol check says which parts of it may be used.
  target_link_options(${name} PRIVATE
    -nostartfiles -nostdlib -T ${linker_script} -Wl,--gc-sections
    -Wl,-Map=$<TARGET_FILE_DIR:${name}>/${name}.map -Wl,--print-memory-usage)
  target_link_libraries(${name} PRIVATE -Wl,--start-group c_nano m gcc -Wl,--end-group)
  set_target_properties(${name} PROPERTIES LINK_DEPENDS ${linker_script})
endfunction()

rbd_firmware_image(rbd-golden-firmware)
rbd_firmware_image(rbd-golden-firmware-mismatch RBD_FIRMWARE_EXPECT_MISMATCH)
# Executed-instruction counts of the int8 encoder and decoder (not timings):
# not built by default and not a test; `cmake --build <dir> --target
# instruction-counts` builds it and runs it under QEMU with -icount shift=0
# (docs/arm-kernels.md).
rbd_firmware_image(rbd-golden-firmware-count RBD_FIRMWARE_COUNT)
set_target_properties(rbd-golden-firmware-count PROPERTIES EXCLUDE_FROM_ALL ON)

if(RBD_BUILD_TESTS)
  find_program(RBD_QEMU_SYSTEM_ARM qemu-system-arm REQUIRED)
  set(qemu_args -M ${RBD_QEMU_MACHINE} -cpu ${RBD_QEMU_CPU} -nographic -monitor none -semihosting)
  function(rbd_firmware_test name image expect_status)
    add_test(NAME ${name}
      COMMAND ${CMAKE_COMMAND} -DQEMU=${RBD_QEMU_SYSTEM_ARM} "-DQEMU_ARGS=${qemu_args}"
              -DELF=$<TARGET_FILE:${image}> -DEXPECT_STATUS=${expect_status}
              -P ${CMAKE_CURRENT_SOURCE_DIR}/run_in_qemu.cmake)
    set_tests_properties(${name} PROPERTIES LABELS unit TIMEOUT 120)
  endfunction()
  rbd_firmware_test(firmware_golden_checks_${RBD_QEMU_CPU} rbd-golden-firmware 0)
  rbd_firmware_test(firmware_golden_mismatch_fails_${RBD_QEMU_CPU} rbd-golden-firmware-mismatch 1)

  # The image may hold nothing but our code and the allow-listed libgcc/newlib
  # symbols (tests/check_runtime_symbols.cmake, with the target's nm).
  add_test(NAME firmware_symbols_${RBD_QEMU_CPU}
    COMMAND ${CMAKE_COMMAND} -DNM=${CMAKE_NM} -DELF=$<TARGET_FILE:rbd-golden-firmware>
            -P ${PROJECT_SOURCE_DIR}/tests/check_runtime_symbols.cmake)
  set_tests_properties(firmware_symbols_${RBD_QEMU_CPU} PROPERTIES LABELS unit)
  add_custom_target(instruction-counts
    COMMAND ${RBD_QEMU_SYSTEM_ARM} ${qemu_args} -icount shift=0 -kernel $<TARGET_FILE:rbd-golden-firmware-count>
    DEPENDS rbd-golden-firmware-count
    VERBATIM)
endif()

# `./rbd footprint`: text/data/bss of the image and of the runtime.
find_program(RBD_ARM_SIZE arm-none-eabi-size REQUIRED)
add_custom_target(footprint
  COMMAND ${CMAKE_COMMAND} -DSIZE=${RBD_ARM_SIZE} -DNM=${CMAKE_NM} -DELF=$<TARGET_FILE:rbd-golden-firmware>
          -DLIB=$<TARGET_FILE:rbd_runtime> -DTARGET=${RBD_FIRMWARE_TARGET_NAME}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/footprint.cmake
  DEPENDS rbd-golden-firmware rbd_runtime
  VERBATIM)
