# 64-bit Arm Linux (ARMv8-A). Scalar float arithmetic is IEEE 754 binary32
# in the FP/SIMD unit with FPCR at its Linux default (round to nearest, no
# flush-to-zero); -ffp-contract=off (cmake/RbdFlightFlags.cmake) keeps the
# compiler from fusing a*b+c into fmadd.
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(RBD_CROSS_TRIPLE aarch64-linux-gnu)
set(RBD_QEMU_ARCH aarch64)
set(RBD_CROSS_ARCH_FLAGS "")
include(${CMAKE_CURRENT_LIST_DIR}/linux-gnu-cross.cmake)
