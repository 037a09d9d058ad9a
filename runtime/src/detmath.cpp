#include "rbd/detmath.h"

#include <cstdint>
#include <cstring>
#include <limits>

namespace rbd {
namespace detmath {
namespace {

// pi and its fractions split into a float head and a float tail
// (head + tail = the real constant to about 2^-48 relative), so that
// results near pi or pi/2 pay one rounding, not two.
constexpr float kPiHi = 3.141592741e+00f;
constexpr float kPiLo = -8.742277657e-08f;
constexpr float kHalfPiHi = 1.570796371e+00f;
constexpr float kHalfPiLo = -4.371138829e-08f;
constexpr float kQuarterPiHi = 7.853981853e-01f;
constexpr float kQuarterPiLo = -2.185569414e-08f;

// tan(pi/8) = sqrt(2) - 1: above it the argument is reduced by pi/4.
constexpr float kTanPiOver8 = 4.142135624e-01f;

// atan(u) = u + u^3 P(u^2) on |u| <= tan(pi/8). P is a degree-4 polynomial
// fitted for near-minimax relative error of atan on that interval (weighted
// least squares on Chebyshev nodes); with these float coefficients the
// approximation error in exact arithmetic is 2.9e-9 relative, far below
// float's 6e-8 half-ulp, so the result's error is the evaluation's rounding.
constexpr float kAtanP0 = -3.333331645e-01f;
constexpr float kAtanP1 = 1.999847144e-01f;
constexpr float kAtanP2 = -1.424353123e-01f;
constexpr float kAtanP3 = 1.059380025e-01f;
constexpr float kAtanP4 = -6.078189611e-02f;

// asin(s) = s + s^3 Q(s^2) on |s| <= 1/2, Q of degree 5 fitted the same way
// (approximation error 1.1e-9 relative in exact arithmetic).
constexpr float kAsinQ0 = 1.666665971e-01f;
constexpr float kAsinQ1 = 7.500503957e-02f;
constexpr float kAsinQ2 = 4.451695457e-02f;
constexpr float kAsinQ3 = 3.180770949e-02f;
constexpr float kAsinQ4 = 1.443863660e-02f;
constexpr float kAsinQ5 = 3.751640394e-02f;

float asin_kernel(float s) noexcept {  // |s| <= 1/2
  const float z = s * s;
  const float q = ((((kAsinQ5 * z + kAsinQ4) * z + kAsinQ3) * z + kAsinQ2) * z + kAsinQ1) * z + kAsinQ0;
  return s + (s * z) * q;
}

float atan_kernel(float u) noexcept {  // |u| <= tan(pi/8)
  const float s = u * u;
  const float p = (((kAtanP4 * s + kAtanP3) * s + kAtanP2) * s + kAtanP1) * s + kAtanP0;
  return u + (u * s) * p;
}

// atan(num / den) for 0 <= num <= den, den > 0. Above tan(pi/8) the
// argument is reduced with atan(t) = pi/4 + atan((t - 1) / (t + 1)), computed
// as (num - den) / (num + den) from the operands themselves: one rounding
// fewer than forming t = num / den first.
float atan_ratio(float num, float den) noexcept {
  if (num <= kTanPiOver8 * den) {
    return atan_kernel(num / den);
  }
  if (den > 1e38f) {
    // num + den would overflow; num > den tan(pi/8) is huge too, so the
    // scaling by a power of two is exact.
    num = 0.25f * num;
    den = 0.25f * den;
  }
  const float u = (num - den) / (num + den);  // in [-tan(pi/8), 0]
  return kQuarterPiHi + (atan_kernel(u) + kQuarterPiLo);
}

float copy_sign(float magnitude, float sign_source) noexcept {
  std::uint32_t m = 0;
  std::uint32_t s = 0;
  std::memcpy(&m, &magnitude, sizeof m);
  std::memcpy(&s, &sign_source, sizeof s);
  m = (m & 0x7fffffffu) | (s & 0x80000000u);
  float out = 0.0f;
  std::memcpy(&out, &m, sizeof out);
  return out;
}

bool sign_bit(float x) noexcept {
  std::uint32_t b = 0;
  std::memcpy(&b, &x, sizeof b);
  return (b & 0x80000000u) != 0u;
}

float abs_value(float x) noexcept { return copy_sign(x, 1.0f); }

bool is_nan(float x) noexcept { return x != x; }

bool is_inf(float x) noexcept { return abs_value(x) == std::numeric_limits<float>::infinity(); }

}  // namespace

bool is_finite(float x) noexcept { return !is_nan(x) && !is_inf(x); }

float sqrt(float x) noexcept { return __builtin_sqrtf(x); }

float atan(float x) noexcept {
  if (is_nan(x)) {
    return x;
  }
  const float t = abs_value(x);
  float r = 0.0f;
  if (t <= 1.0f) {
    r = atan_ratio(t, 1.0f);
  } else if (is_inf(t)) {
    r = kHalfPiHi;
  } else {
    // atan(t) = pi/2 - atan(1/t).
    r = kHalfPiHi + (kHalfPiLo - atan_ratio(1.0f, t));
  }
  return copy_sign(r, x);
}

float atan2(float y, float x) noexcept {
  if (is_nan(x) || is_nan(y)) {
    return std::numeric_limits<float>::quiet_NaN();
  }
  const float ay = abs_value(y);
  const float ax = abs_value(x);
  const bool x_negative = sign_bit(x);
  float r = 0.0f;  // result for y >= 0; the sign of y is applied at the end
  if (is_inf(ax) && is_inf(ay)) {
    r = x_negative ? 3.0f * kQuarterPiHi : kQuarterPiHi;
  } else if (ay <= ax) {
    // Also covers y = +-0 (with x = +-0: atan2(+-0, +0) = +-0, atan2(+-0, -0) = +-pi).
    const float a = (ay == 0.0f) ? 0.0f : (is_inf(ax) ? 0.0f : atan_ratio(ay, ax));
    r = x_negative ? kPiHi + (kPiLo - a) : a;
  } else {
    // |y| > |x|: atan2 = pi/2 -+ atan(|x|/|y|).
    const float a = is_inf(ay) ? 0.0f : atan_ratio(ax, ay);
    r = x_negative ? kHalfPiHi + (kHalfPiLo + a) : kHalfPiHi + (kHalfPiLo - a);
  }
  return copy_sign(r, y);
}

float acos(float x) noexcept {
  if (is_nan(x) || x > 1.0f || x < -1.0f) {
    return std::numeric_limits<float>::quiet_NaN();
  }
  if (x >= -0.5f && x <= 0.5f) {
    return kHalfPiHi + (kHalfPiLo - asin_kernel(x));  // acos x = pi/2 - asin x
  }
  // Near +-1, acos(x) = 2 asin(sqrt((1 - x)/2)) and acos(-x) = pi - acos(x);
  // (1 - x)/2 is exact for x >= 1/2 (Sterbenz), so the half-angle keeps full
  // relative accuracy where acos itself goes to 0.
  if (x > 0.5f) {
    return 2.0f * asin_kernel(sqrt(0.5f * (1.0f - x)));
  }
  return kPiHi + (kPiLo - 2.0f * asin_kernel(sqrt(0.5f * (1.0f + x))));
}

float exp(float x) noexcept {
  if (is_nan(x)) {
    return x;
  }
  if (x > 88.72283f) {
    return std::numeric_limits<float>::infinity();
  }
  if (x < -87.33654f) {
    return 0.0f;
  }
  constexpr float kLog2e = 1.442695041e+00f;
  constexpr float kLn2Hi = 6.93359375e-01f;      // 9 significant bits: k * kLn2Hi is exact
  constexpr float kLn2Lo = -2.121944400e-04f;    // ln 2 - kLn2Hi
  const float t = x * kLog2e;
  const std::int32_t k = round_to_int(t);
  const float kf = static_cast<float>(k);
  const float r = (x - kf * kLn2Hi) - kf * kLn2Lo;  // |r| <= ~0.347
  // exp(r) = sum r^n / n!, n <= 7, Horner from the highest term.
  float p = 1.984126984e-04f;                 // 1/5040
  p = p * r + 1.388888889e-03f;               // 1/720
  p = p * r + 8.333333333e-03f;               // 1/120
  p = p * r + 4.166666667e-02f;               // 1/24
  p = p * r + 1.666666667e-01f;               // 1/6
  p = p * r + 0.5f;
  p = p * r + 1.0f;
  p = p * r + 1.0f;
  // 2^k for k in [-126, 128]: k = 128 only for x just below the overflow bound.
  const std::int32_t k_bounded = k > 127 ? 127 : k;
  const std::uint32_t bits = static_cast<std::uint32_t>(k_bounded + 127) << 23;
  float scale = 0.0f;
  std::memcpy(&scale, &bits, sizeof scale);
  p = p * scale;
  return k > 127 ? p * 2.0f : p;
}

std::int32_t round_to_int(float x) noexcept {
  if (is_nan(x)) {
    return 0;
  }
  if (x >= 2147483520.0f) {
    return INT32_MAX;
  }
  if (x <= -2147483648.0f) {
    return INT32_MIN;
  }
  // Truncation toward zero, then the half-way correction.
  const std::int32_t t = static_cast<std::int32_t>(x);
  const float frac = x - static_cast<float>(t);  // exact for |x| < 2^24; 0 above (x is an integer)
  if (frac >= 0.5f) {
    return t + 1;
  }
  if (frac <= -0.5f) {
    return t - 1;
  }
  return t;
}

}  // namespace detmath
}  // namespace rbd
