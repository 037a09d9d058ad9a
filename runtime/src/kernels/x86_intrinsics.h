// What the x86-64 kernel files (x86_cpu.cpp, x86_avx512.cpp, x86_avx2.cpp,
// x86_f32.cpp) share: RBD_X86_INTRINSICS is 1 where they are built with
// intrinsics (x86-64, GCC or Clang) and 0 elsewhere, where their functions
// compile to stubs that decline; the intrinsics' header; and the bracket
// around intrinsic code. Intrinsics take and return vector types through
// their documented casts (and their loads and stores take pointer casts to
// vector types), which the flight warnings would flag: between
// RBD_X86_INTRINSICS_BEGIN and RBD_X86_INTRINSICS_END those warnings are off.
#pragma once

#if defined(__x86_64__) && (defined(__GNUC__) || defined(__clang__))
#define RBD_X86_INTRINSICS 1  // NOLINT(cppcoreguidelines-macro-usage): tested by #if
#include <immintrin.h>
// NOLINTNEXTLINE(cppcoreguidelines-macro-usage): pragmas, not a constant
#define RBD_X86_INTRINSICS_BEGIN                                   \
  _Pragma("GCC diagnostic push")                                   \
  _Pragma("GCC diagnostic ignored \"-Wold-style-cast\"")           \
  _Pragma("GCC diagnostic ignored \"-Wcast-align\"")               \
  _Pragma("GCC diagnostic ignored \"-Wsign-conversion\"")          \
  _Pragma("GCC diagnostic ignored \"-Wconversion\"")
// NOLINTNEXTLINE(cppcoreguidelines-macro-usage): a pragma, not a constant
#define RBD_X86_INTRINSICS_END _Pragma("GCC diagnostic pop")
#else
#define RBD_X86_INTRINSICS 0  // NOLINT(cppcoreguidelines-macro-usage): tested by #if
#endif
