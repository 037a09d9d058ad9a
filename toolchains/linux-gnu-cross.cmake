# Shared part of the Linux cross toolchains (Debian's g++-<triple> packages).
# The including file sets RBD_CROSS_TRIPLE, RBD_QEMU_ARCH and
# CMAKE_SYSTEM_PROCESSOR first.
#
# Headers: Debian's cross compilers search the host's /usr/include last.
# -isysroot moves that one entry to /usr/<triple>/usr/include, which does not
# exist, so a cross build sees the target's C/C++ library headers and nothing
# else; host-side test dependencies come in one folder at a time
# (cmake/RbdCrossTestDeps.cmake). Libraries and the target's headers are
# found under /usr/<triple> only.
#
# Tests: CTest runs every test executable through qemu-user, with -L pointing
# at the target's dynamic loader and shared libraries.
set(CMAKE_SYSTEM_NAME Linux)

set(CMAKE_C_COMPILER ${RBD_CROSS_TRIPLE}-gcc)
set(CMAKE_CXX_COMPILER ${RBD_CROSS_TRIPLE}-g++)

set(CMAKE_C_FLAGS_INIT "-isysroot /usr/${RBD_CROSS_TRIPLE} ${RBD_CROSS_ARCH_FLAGS}")
set(CMAKE_CXX_FLAGS_INIT "-isysroot /usr/${RBD_CROSS_TRIPLE} ${RBD_CROSS_ARCH_FLAGS}")

set(CMAKE_FIND_ROOT_PATH /usr/${RBD_CROSS_TRIPLE})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE ONLY)

find_program(RBD_QEMU_USER qemu-${RBD_QEMU_ARCH} REQUIRED)
set(CMAKE_CROSSCOMPILING_EMULATOR ${RBD_QEMU_USER} -L /usr/${RBD_CROSS_TRIPLE})
