// Deterministic scalar functions of the runtime.
//
// libm's transcendental functions differ between C libraries and versions,
// so the runtime never calls them. These are built from + - * / and sqrt
// only; IEEE 754 rounds each of those correctly, so with FMA contraction off
// (-ffp-contract=off) the result bits are the same on every conforming
// compiler and CPU. Accuracy against a correctly rounded reference is
// measured in tests/unit/detmath_test.cpp and stated in docs/numerics.md.
#pragma once

#include <cstdint>

namespace rbd {
namespace detmath {

// sqrt(x), one correctly rounded IEEE 754 operation (sqrtss / vsqrt.f32);
// NaN for x < 0.
float sqrt(float x) noexcept;

// atan(x) in [-pi/2, pi/2].
float atan(float x) noexcept;

// atan2(y, x) in [-pi, pi], with the quadrant, signed-zero and infinity
// cases of C99 Annex F; NaN if either input is NaN.
float atan2(float y, float x) noexcept;

// acos(x) in [0, pi] for x in [-1, 1]; NaN outside.
// Computed as pi/2 - asin(x) on [-1/2, 1/2] and from the half-angle
// 2 asin(sqrt((1 -+ x)/2)) nearer +-1, where the argument is exact.
float acos(float x) noexcept;

// exp(x). Range reduction x = k ln2 + r (ln2 split so k ln2_hi is exact),
// degree-7 Taylor polynomial on |r| <= ln2/2 (truncation 6e-9 relative),
// scaling by 2^k through the exponent bits. 0 below -87.3 (no subnormal
// results), +Inf above 88.72, NaN for NaN.
float exp(float x) noexcept;

// Nearest integer, ties away from zero, for |x| < 2^31 (saturates beyond).
std::int32_t round_to_int(float x) noexcept;

// True when x is neither NaN nor +-Inf.
bool is_finite(float x) noexcept;

}  // namespace detmath
}  // namespace rbd
