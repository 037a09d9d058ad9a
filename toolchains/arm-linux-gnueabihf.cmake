# 32-bit Arm Linux, hard-float ABI (Debian armhf: ARMv7-A, Thumb-2, VFPv3-D16).
# The FPU is pinned to VFPv3-D16 rather than left to the compiler's default:
# float arithmetic runs in scalar VFP instructions, which are IEEE 754 with
# full denormal support under Linux's default FPSCR. NEON is not enabled;
# GCC would not use it for float arithmetic without -funsafe-math-optimizations
# anyway, because NEON's float unit always flushes denormals to zero.
set(CMAKE_SYSTEM_PROCESSOR armv7l)
set(RBD_CROSS_TRIPLE arm-linux-gnueabihf)
set(RBD_QEMU_ARCH arm)
set(RBD_CROSS_ARCH_FLAGS "-march=armv7-a+fp -mfpu=vfpv3-d16 -mfloat-abi=hard -mthumb")
include(${CMAKE_CURRENT_LIST_DIR}/linux-gnu-cross.cmake)
