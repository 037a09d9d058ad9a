// The runtime's own atan2 / atan / acos against libm's double-precision
// functions rounded to float (a correctly rounded reference in practice).
#include "rbd/detmath.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <iostream>
#include <limits>
#include <random>

#include "test_support.h"

namespace {

using rbd_test::ulp_distance;

float reference_atan2(float y, float x) {
  return static_cast<float>(std::atan2(static_cast<double>(y), static_cast<double>(x)));
}

float reference_acos(float x) { return static_cast<float>(std::acos(static_cast<double>(x))); }

float from_bits(std::uint32_t b) {
  float f = 0.0f;
  std::memcpy(&f, &b, sizeof f);
  return f;
}

// A float with random sign and a magnitude log-uniform over [2^-60, 2^60].
float random_wide(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> e(-60.0, 60.0);
  std::bernoulli_distribution s(0.5);
  const double m = std::exp2(e(rng));
  return static_cast<float>(s(rng) ? -m : m);
}

TEST(Detmath, Atan2WithinTwoUlpOfCorrectlyRounded) {
  std::mt19937_64 rng(20261213);
  std::uniform_real_distribution<float> unit(-1.0f, 1.0f);
  std::int64_t max_ulp = 0;
  std::int64_t exact = 0;
  const int n = 2000000;
  for (int i = 0; i < n; ++i) {
    // Half the pairs of comparable magnitude (the common case), half spread
    // over 36 decades (tiny and huge ratios, all quadrants).
    const float y = (i % 2 == 0) ? unit(rng) : random_wide(rng);
    const float x = (i % 2 == 0) ? unit(rng) : random_wide(rng);
    const std::int64_t d = ulp_distance(rbd::detmath::atan2(y, x), reference_atan2(y, x));
    max_ulp = d > max_ulp ? d : max_ulp;
    exact += (d == 0) ? 1 : 0;
  }
  std::cout << "atan2: max " << max_ulp << " ulp over " << n << " pairs, "
            << 100.0 * static_cast<double>(exact) / n << "% correctly rounded\n";
  RecordProperty("atan2_max_ulp", static_cast<int>(max_ulp));
  EXPECT_LE(max_ulp, 2);
}

TEST(Detmath, AtanWithinTwoUlpOverAllMagnitudes) {
  // Every 61st positive float from the smallest normal to 2^64 (and its negative).
  std::int64_t max_ulp = 0;
  for (std::uint32_t b = 0x00800000u; b < 0x5f800000u; b += 61u) {
    const float x = from_bits(b);
    const float ref = static_cast<float>(std::atan(static_cast<double>(x)));
    const std::int64_t d = ulp_distance(rbd::detmath::atan(x), ref);
    max_ulp = d > max_ulp ? d : max_ulp;
    ASSERT_EQ(rbd::detmath::atan(-x), -rbd::detmath::atan(x));
  }
  std::cout << "atan: max " << max_ulp << " ulp\n";
  EXPECT_LE(max_ulp, 2);
}

TEST(Detmath, AcosWithinTwoUlpOverItsDomain) {
  // Every 61st float in [0, 1] and its negative: 3.5e7 arguments.
  std::int64_t max_ulp = 0;
  float worst = 0.0f;
  for (std::uint32_t b = 0u; b <= 0x3f800000u; b += 61u) {
    for (float x : {from_bits(b), -from_bits(b)}) {
      const std::int64_t d = ulp_distance(rbd::detmath::acos(x), reference_acos(x));
      if (d > max_ulp) {
        max_ulp = d;
        worst = x;
      }
    }
  }
  std::cout << "acos: max " << max_ulp << " ulp (at x = " << worst << ")\n";
  RecordProperty("acos_max_ulp", static_cast<int>(max_ulp));
  EXPECT_LE(max_ulp, 1);
  // The ends of the domain are exact.
  EXPECT_EQ(rbd::detmath::acos(1.0f), 0.0f);
  EXPECT_EQ(rbd::detmath::acos(-1.0f), reference_acos(-1.0f));
  EXPECT_EQ(rbd::detmath::acos(0.0f), reference_acos(0.0f));
}

TEST(Detmath, SpecialValuesFollowC99AnnexF) {
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float pi = reference_atan2(0.0f, -1.0f);
  const float half_pi = reference_atan2(1.0f, 0.0f);
  struct Case {
    float y, x, expected;
  };
  const Case cases[] = {
      {0.0f, 1.0f, 0.0f},        {-0.0f, 1.0f, -0.0f},     {0.0f, -1.0f, pi},          {-0.0f, -1.0f, -pi},
      {0.0f, 0.0f, 0.0f},        {-0.0f, 0.0f, -0.0f},     {0.0f, -0.0f, pi},          {-0.0f, -0.0f, -pi},
      {1.0f, 0.0f, half_pi},     {-1.0f, 0.0f, -half_pi},  {1.0f, -0.0f, half_pi},     {inf, 1.0f, half_pi},
      {-inf, -1.0f, -half_pi},   {1.0f, inf, 0.0f},        {1.0f, -inf, pi},           {-1.0f, -inf, -pi},
      {inf, inf, reference_atan2(inf, inf)},               {inf, -inf, reference_atan2(inf, -inf)},
      {-inf, inf, reference_atan2(-inf, inf)},             {1.0f, 1.0f, reference_atan2(1.0f, 1.0f)},
      // Near overflow (num + den would overflow) and subnormal operands.
      {3.0e38f, 3.4e38f, reference_atan2(3.0e38f, 3.4e38f)},
      {-3.4e38f, -3.0e38f, reference_atan2(-3.4e38f, -3.0e38f)},
      {3.0e38f, 3.0e38f, reference_atan2(3.0e38f, 3.0e38f)},
      {1e-40f, 2e-40f, reference_atan2(1e-40f, 2e-40f)},
      {-3e-45f, 1e-45f, reference_atan2(-3e-45f, 1e-45f)},
  };
  for (const Case& c : cases) {
    const float got = rbd::detmath::atan2(c.y, c.x);
    EXPECT_LE(ulp_distance(got, c.expected), 2) << "atan2(" << c.y << ", " << c.x << ")";
    EXPECT_EQ(std::signbit(got), std::signbit(c.expected)) << "atan2(" << c.y << ", " << c.x << ")";
  }
  EXPECT_TRUE(std::isnan(rbd::detmath::atan2(nan, 1.0f)));
  EXPECT_TRUE(std::isnan(rbd::detmath::atan2(1.0f, nan)));
  EXPECT_TRUE(std::isnan(rbd::detmath::acos(1.0000001f)));
  EXPECT_TRUE(std::isnan(rbd::detmath::acos(-1.0000001f)));
  EXPECT_TRUE(std::isnan(rbd::detmath::acos(nan)));
  EXPECT_EQ(rbd::detmath::atan(inf), half_pi);
  EXPECT_FALSE(rbd::detmath::is_finite(inf));
  EXPECT_FALSE(rbd::detmath::is_finite(nan));
  EXPECT_TRUE(rbd::detmath::is_finite(std::numeric_limits<float>::max()));
}

TEST(Detmath, SqrtIsCorrectlyRounded) {
  std::mt19937_64 rng(7);
  for (int i = 0; i < 100000; ++i) {
    const float x = std::fabs(random_wide(rng));
    EXPECT_EQ(rbd::detmath::sqrt(x), static_cast<float>(std::sqrt(static_cast<double>(x)))) << x;
  }
}

}  // namespace
