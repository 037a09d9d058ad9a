# Shared part of the bare-metal Arm toolchains (GNU Arm Embedded, newlib).
# The including file sets RBD_ARM_CPU_FLAGS first.
#
# Bare metal: no operating system, so CMake's compiler checks build static
# libraries instead of linking executables; the firmware supplies its own
# startup code and linker script (firmware_examples/cortex_m_qemu). The
# compiler's own newlib and libstdc++ headers are the only system headers:
# arm-none-eabi-g++ never searches the host's /usr/include.
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)

set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_CXX_COMPILER arm-none-eabi-g++)
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)

# CPU flags go to every compile and every link (the link picks the matching
# multilib of newlib and libgcc from them). Sections per function and per
# object let the linker drop whatever the firmware does not reach.
set(CMAKE_C_FLAGS_INIT "${RBD_ARM_CPU_FLAGS} -ffunction-sections -fdata-sections")
set(CMAKE_CXX_FLAGS_INIT "${RBD_ARM_CPU_FLAGS} -ffunction-sections -fdata-sections")

set(CMAKE_FIND_ROOT_PATH /usr/lib/arm-none-eabi)
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)
