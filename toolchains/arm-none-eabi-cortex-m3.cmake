# Cortex-M3: ARMv7-M, Thumb-2, no FPU. Float arithmetic is libgcc's software
# IEEE 754 (__aeabi_fadd, __aeabi_fmul, ...: round to nearest even, denormals
# supported) and sqrt is newlib's sqrtf, a correctly rounded bit-by-bit square
# root, so the bits are those of the hardware FPUs.
set(RBD_ARM_CPU_FLAGS "-mcpu=cortex-m3 -mthumb -mfloat-abi=soft")
set(RBD_ARM_CPU cortex-m3)
set(RBD_ARM_HAS_FPU OFF)
include(${CMAKE_CURRENT_LIST_DIR}/arm-none-eabi.cmake)
