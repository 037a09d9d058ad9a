// Scalar int8 x int8 -> int32 dot product: the machine's plain-C++ int8
// multiply-accumulate rate, compiled with the flight runtime's flags (no SIMD
// intrinsics). Four independent accumulators, so no add waits on the previous
// one. Built twice (bench/CMakeLists.txt): once exactly as the runtime is
// compiled, once with the auto-vectoriser off (the scalar rate).
#include "int8_mac.h"

std::int32_t RBD_BENCH_MAC_FN(const std::int8_t* a, const std::int8_t* b, std::uint32_t n) noexcept {
  std::int32_t s0 = 0, s1 = 0, s2 = 0, s3 = 0;
  for (std::uint32_t i = 0; i + 4 <= n; i += 4) {
    s0 += static_cast<std::int32_t>(a[i]) * static_cast<std::int32_t>(b[i]);
    s1 += static_cast<std::int32_t>(a[i + 1]) * static_cast<std::int32_t>(b[i + 1]);
    s2 += static_cast<std::int32_t>(a[i + 2]) * static_cast<std::int32_t>(b[i + 2]);
    s3 += static_cast<std::int32_t>(a[i + 3]) * static_cast<std::int32_t>(b[i + 3]);
  }
  return s0 + s1 + s2 + s3;
}
