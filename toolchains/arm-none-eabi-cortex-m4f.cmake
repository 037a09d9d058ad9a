# Cortex-M4F: ARMv7E-M, Thumb-2, single-precision FPU (FPv4-SP-D16), hard-float
# ABI. Float + - * / sqrt are single FPU instructions (vsqrt.f32 for sqrt); the
# FPU resets to round-to-nearest with flush-to-zero and default-NaN off, so it
# is IEEE 754 including denormals. Double precision would be software, and
# the runtime uses none (-Wdouble-promotion). The reset handler enables the
# FPU (CPACR) before any float instruction runs.
set(RBD_ARM_CPU_FLAGS "-mcpu=cortex-m4 -mthumb -mfloat-abi=hard -mfpu=fpv4-sp-d16")
set(RBD_ARM_CPU cortex-m4)
set(RBD_ARM_HAS_FPU ON)
include(${CMAKE_CURRENT_LIST_DIR}/arm-none-eabi.cmake)
