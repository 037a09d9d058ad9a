# 64-bit RISC-V Linux (RV64GC, LP64D ABI). The F/D extensions are IEEE 754
# with dynamic rounding mode at its default (round to nearest even) and no
# flush-to-zero mode exists; -ffp-contract=off keeps fmadd.s out.
set(CMAKE_SYSTEM_PROCESSOR riscv64)
set(RBD_CROSS_TRIPLE riscv64-linux-gnu)
set(RBD_QEMU_ARCH riscv64)
set(RBD_CROSS_ARCH_FLAGS "")
include(${CMAKE_CURRENT_LIST_DIR}/linux-gnu-cross.cmake)
