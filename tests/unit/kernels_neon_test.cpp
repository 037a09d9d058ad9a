// The aarch64 Advanced SIMD kernels (arm_neon.cpp) against the reference
// kernels, bit for bit: int8 convolution and dense layers on both paths
// (widening smlal, and sdot where the CPU has the dot-product extension),
// float32 convolution and dense layers with signed zeros and subnormals,
// and ELU over a large sample of float bit patterns. On other targets the
// kernels must decline, and the comparisons are skipped.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "kernels/arm_neon.h"
#include "kernels/reference.h"
#include "rbd/network.h"

namespace {

using rbd::kernels::Conv2dGeometry;
using rbd::kernels::neon::Int8Path;

#if defined(__aarch64__)
constexpr bool kOnAarch64 = true;
#else
constexpr bool kOnAarch64 = false;
#endif

Conv2dGeometry geometry(std::uint32_t c_in, std::uint32_t h, std::uint32_t w, std::uint32_t c_out, std::uint32_t k,
                        std::uint32_t stride, std::uint32_t pad) {
  Conv2dGeometry g{};
  g.in_channels = c_in;
  g.in_height = h;
  g.in_width = w;
  g.out_channels = c_out;
  g.kernel = k;
  g.stride = stride;
  g.padding = pad;
  g.out_height = (h + 2 * pad - k) / stride + 1;
  g.out_width = (w + 2 * pad - k) / stride + 1;
  return g;
}

std::size_t out_size(const Conv2dGeometry& g) {
  return static_cast<std::size_t>(g.out_channels) * g.out_height * g.out_width;
}

// ---- int8 ----

struct Layer {
  Conv2dGeometry g{};
  std::vector<std::int8_t> in, w;
  std::vector<std::int32_t> b, multiplier;
  std::vector<std::uint8_t> shift;
  std::int32_t zp_in = 0, zp_out = 0;
};

// Within the verifier's bounds: weights in [-127, 127], |bias| + fan_in *
// 127 * 255 <= INT32_MAX, shifts in [1, 62]. extreme: values and zero
// points at -128 / 127, weights at +-127, biases at the headroom.
Layer random_layer(std::mt19937& rng, const Conv2dGeometry& g, bool extreme) {
  Layer L;
  L.g = g;
  std::uniform_int_distribution<int> i8(-128, 127), w8(-127, 127), pick(0, 4);
  L.in.resize(static_cast<std::size_t>(g.in_channels) * g.in_height * g.in_width);
  for (auto& v : L.in) v = static_cast<std::int8_t>(extreme ? (pick(rng) < 2 ? -128 : 127) : i8(rng));
  L.w.resize(static_cast<std::size_t>(g.out_channels) * g.in_channels * g.kernel * g.kernel);
  for (auto& v : L.w) {
    v = static_cast<std::int8_t>(extreme ? (pick(rng) < 2 ? -127 : 127) : (pick(rng) == 0 ? 0 : w8(rng)));
  }
  const std::int64_t fan_in = static_cast<std::int64_t>(g.in_channels) * g.kernel * g.kernel;
  const std::int64_t headroom = std::int64_t{2147483647} - fan_in * 127 * 255;
  std::uniform_int_distribution<std::int64_t> bias(-std::min<std::int64_t>(headroom, 1 << 20),
                                                   std::min<std::int64_t>(headroom, 1 << 20));
  std::uniform_int_distribution<std::int32_t> mult(1 << 29, 2147483647);
  std::uniform_int_distribution<int> sh(extreme ? 1 : 20, extreme ? 62 : 40);
  for (std::uint32_t o = 0; o < g.out_channels; ++o) {
    L.b.push_back(static_cast<std::int32_t>(extreme ? (o % 2 ? headroom : -headroom) : bias(rng)));
    L.multiplier.push_back(mult(rng));
    L.shift.push_back(static_cast<std::uint8_t>(sh(rng)));
  }
  L.zp_in = extreme ? (pick(rng) < 2 ? -128 : 127) : i8(rng);
  L.zp_out = extreme ? (pick(rng) < 2 ? -128 : 127) : i8(rng);
  return L;
}

std::vector<std::int8_t> conv_reference(const Layer& L) {
  std::vector<std::int8_t> out(out_size(L.g), 0x55);
  rbd::kernels::conv2d_i8(L.g, L.in.data(), L.zp_in, L.w.data(), L.b.data(), L.multiplier.data(), L.shift.data(),
                          L.zp_out, out.data());
  return out;
}

// The path's output, or an empty vector when it declines (the output then
// must be untouched).
std::vector<std::int8_t> conv_path(const Layer& L, Int8Path path) {
  std::vector<std::int8_t> out(out_size(L.g), 0x55);
  if (!rbd::kernels::neon::conv2d_i8_path(path, L.g, L.in.data(), L.zp_in, L.w.data(), L.b.data(),
                                          L.multiplier.data(), L.shift.data(), L.zp_out, out.data())) {
    for (const std::int8_t v : out) EXPECT_EQ(v, 0x55);
    out.clear();
  }
  return out;
}

std::vector<std::int8_t> conv_dispatch(const Layer& L) {
  std::vector<std::int8_t> out(out_size(L.g), 0x55);
  if (!rbd::kernels::conv2d_i8_neon(L.g, L.in.data(), L.zp_in, L.w.data(), L.b.data(), L.multiplier.data(),
                                    L.shift.data(), L.zp_out, out.data())) {
    out.clear();
  }
  return out;
}

// The paper's layers (encoder, bottleneck, decoder) and odd shapes: channel
// counts off multiples of 4 / 8 / 16, paddings 0 to 2, kernels 1 to 5.
std::vector<Conv2dGeometry> int8_shapes() {
  std::vector<Conv2dGeometry> s = {
      geometry(3, 28, 28, 16, 3, 1, 0),  geometry(16, 26, 26, 16, 3, 1, 0), geometry(16, 12, 12, 32, 3, 1, 0),
      geometry(32, 10, 10, 32, 3, 1, 0), geometry(32, 8, 8, 32, 3, 1, 1),   geometry(32, 16, 16, 16, 3, 1, 1),
      geometry(16, 32, 32, 16, 3, 1, 0), geometry(16, 30, 30, 3, 3, 1, 0),  geometry(1, 1, 1, 1, 1, 1, 0),
      geometry(5, 7, 9, 7, 1, 1, 0),     geometry(7, 9, 13, 5, 5, 1, 2),    geometry(13, 11, 6, 9, 3, 1, 2),
      geometry(2, 5, 5, 3, 5, 1, 2),     geometry(9, 17, 19, 17, 4, 1, 1),  geometry(6, 3, 40, 6, 2, 1, 1),
      geometry(33, 6, 6, 2, 2, 1, 0),    geometry(4, 4, 4, 4, 3, 1, 2),     geometry(3, 2, 2, 3, 5, 1, 2),
      geometry(2, 12, 13, 5, 9, 1, 4),
  };
  return s;
}

void expect_int8_paths_match(const Layer& L, const char* what) {
  const std::vector<std::int8_t> ref = conv_reference(L);
  const std::vector<std::int8_t> wide = conv_path(L, Int8Path::kWidening);
  ASSERT_FALSE(wide.empty()) << what << ": the widening path declined";
  EXPECT_EQ(wide, ref) << what << ": widening";
  if (rbd::kernels::neon::dotprod_available()) {
    const std::vector<std::int8_t> dot = conv_path(L, Int8Path::kDotProduct);
    ASSERT_FALSE(dot.empty()) << what << ": the dot-product path declined";
    EXPECT_EQ(dot, ref) << what << ": dot product";
  }
  const std::vector<std::int8_t> any = conv_dispatch(L);
  ASSERT_FALSE(any.empty()) << what;
  EXPECT_EQ(any, ref) << what << ": dispatcher";
}

TEST(NeonInt8Conv, MatchesReferenceBitForBit) {
  if (!kOnAarch64) {
    GTEST_SKIP() << "not aarch64: the NEON kernels decline (checked in DeclinesOffTarget)";
  }
  std::mt19937 rng(20260101u);
  for (const Conv2dGeometry& g : int8_shapes()) {
    for (int trial = 0; trial < 3; ++trial) {
      const Layer L = random_layer(rng, g, trial == 2);
      const std::string what = std::to_string(g.in_channels) + "->" + std::to_string(g.out_channels) + " " +
                               std::to_string(g.in_height) + "x" + std::to_string(g.in_width) + " k" +
                               std::to_string(g.kernel) + " p" + std::to_string(g.padding) + " trial " +
                               std::to_string(trial);
      expect_int8_paths_match(L, what.c_str());
    }
  }
}

TEST(NeonInt8Conv, RandomShapes) {
  if (!kOnAarch64) {
    GTEST_SKIP() << "not aarch64";
  }
  std::mt19937 rng(77u);
  // Up to 20 channels: 20 x 5 x 5 taps fit both paths' weight buffers.
  std::uniform_int_distribution<std::uint32_t> ch(1, 20), size(1, 24), kern(1, 5), pad(0, 2), ext(0, 3);
  int run = 0;
  for (int trial = 0; trial < 120; ++trial) {
    const std::uint32_t k = kern(rng);
    const std::uint32_t p = pad(rng);
    const std::uint32_t h = size(rng);
    const std::uint32_t w = size(rng);
    if (h + 2 * p < k || w + 2 * p < k) continue;
    const Layer L = random_layer(rng, geometry(ch(rng), h, w, ch(rng), k, 1, p), ext(rng) == 0);
    expect_int8_paths_match(L, ("random trial " + std::to_string(trial)).c_str());
    ++run;
  }
  EXPECT_GT(run, 60);
}

TEST(NeonInt8Conv, DeclinesOutsideItsPath) {
  std::mt19937 rng(5u);
  // Stride 2, and a layer whose staged band exceeds the stack buffer.
  for (const Conv2dGeometry& g : {geometry(4, 9, 9, 4, 3, 2, 1), geometry(64, 8, 1000, 4, 3, 1, 1)}) {
    const Layer L = random_layer(rng, g, false);
    EXPECT_TRUE(conv_path(L, Int8Path::kWidening).empty());
    EXPECT_TRUE(conv_path(L, Int8Path::kDotProduct).empty());
    EXPECT_TRUE(conv_dispatch(L).empty());
    // The network's kernel still gives the reference's bits.
    std::vector<std::int8_t> fast(out_size(g), 0x55);
    rbd::kernels::conv2d_i8_fast(L.g, L.in.data(), L.zp_in, L.w.data(), L.b.data(), L.multiplier.data(),
                                 L.shift.data(), L.zp_out, fast.data());
    EXPECT_EQ(fast, conv_reference(L));
  }
}

struct DenseLayer {
  std::uint32_t n_in = 0, n_out = 0;
  std::vector<std::int8_t> in, w;
  std::vector<std::int32_t> b, multiplier;
  std::vector<std::uint8_t> shift;
  std::int32_t zp_in = 0, zp_out = 0;
};

DenseLayer random_dense(std::mt19937& rng, std::uint32_t n_in, std::uint32_t n_out, bool extreme) {
  const Layer conv = random_layer(rng, geometry(n_in, 1, 1, n_out, 1, 1, 0), extreme);
  DenseLayer d;
  d.n_in = n_in;
  d.n_out = n_out;
  d.in = conv.in;
  d.w = conv.w;  // OIHW with H = W = 1: row-major [n_out][n_in]
  d.b = conv.b;
  d.multiplier = conv.multiplier;
  d.shift = conv.shift;
  d.zp_in = conv.zp_in;
  d.zp_out = conv.zp_out;
  return d;
}

TEST(NeonInt8Dense, BothPathsMatchReference) {
  if (!kOnAarch64) {
    GTEST_SKIP() << "not aarch64";
  }
  std::mt19937 rng(99u);
  for (const std::uint32_t n_in : {1u, 3u, 15u, 16u, 17u, 31u, 64u, 100u, 255u, 512u, 1000u, 1500u}) {
    for (const std::uint32_t n_out : {1u, 3u, 8u, 13u}) {
      for (const bool extreme : {false, true}) {
        const DenseLayer d = random_dense(rng, n_in, n_out, extreme);
        std::vector<std::int8_t> ref(n_out, 0x55), wide(n_out, 0x55), dot(n_out, 0x55), any(n_out, 0x55);
        rbd::kernels::dense_i8(n_in, n_out, d.in.data(), d.zp_in, d.w.data(), d.b.data(), d.multiplier.data(),
                               d.shift.data(), d.zp_out, ref.data());
        ASSERT_TRUE(rbd::kernels::neon::dense_i8_path(Int8Path::kWidening, n_in, n_out, d.in.data(), d.zp_in,
                                                      d.w.data(), d.b.data(), d.multiplier.data(), d.shift.data(),
                                                      d.zp_out, wide.data()));
        EXPECT_EQ(wide, ref) << n_in << " x " << n_out;
        if (rbd::kernels::neon::dotprod_available()) {
          ASSERT_TRUE(rbd::kernels::neon::dense_i8_path(Int8Path::kDotProduct, n_in, n_out, d.in.data(), d.zp_in,
                                                        d.w.data(), d.b.data(), d.multiplier.data(),
                                                        d.shift.data(), d.zp_out, dot.data()));
          EXPECT_EQ(dot, ref) << n_in << " x " << n_out;
        }
        ASSERT_TRUE(rbd::kernels::dense_i8_neon(n_in, n_out, d.in.data(), d.zp_in, d.w.data(), d.b.data(),
                                                d.multiplier.data(), d.shift.data(), d.zp_out, any.data()));
        EXPECT_EQ(any, ref);
      }
    }
  }
}

// ---- float32 ----

float from_bits(std::uint32_t u) {
  float f = 0.0f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

std::uint32_t to_bits(float f) {
  std::uint32_t u = 0;
  std::memcpy(&u, &f, sizeof u);
  return u;
}

// Mostly normal values, with +-0 and subnormals mixed in.
float special_value(std::mt19937& rng) {
  std::uniform_int_distribution<int> pick(0, 9);
  std::uniform_real_distribution<float> normal(-2.0f, 2.0f);
  std::uniform_int_distribution<std::uint32_t> mantissa(1u, 0x7fffffu);
  switch (pick(rng)) {
    case 0:
      return 0.0f;
    case 1:
      return -0.0f;
    case 2:
      return from_bits(mantissa(rng) | (pick(rng) < 5 ? 0x80000000u : 0u));  // subnormal
    default:
      return normal(rng);
  }
}

struct F32Layer {
  Conv2dGeometry g{};
  std::vector<float> in, w, b;
};

F32Layer random_f32(std::mt19937& rng, const Conv2dGeometry& g) {
  F32Layer L;
  L.g = g;
  L.in.resize(static_cast<std::size_t>(g.in_channels) * g.in_height * g.in_width);
  L.w.resize(static_cast<std::size_t>(g.out_channels) * g.in_channels * g.kernel * g.kernel);
  L.b.resize(g.out_channels);
  for (auto& v : L.in) v = special_value(rng);
  for (auto& v : L.w) v = special_value(rng);
  for (auto& v : L.b) v = special_value(rng);
  return L;
}

void expect_same_bits(const std::vector<float>& got, const std::vector<float>& want, const std::string& what) {
  ASSERT_EQ(got.size(), want.size());
  std::size_t bad = 0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    if (to_bits(got[i]) != to_bits(want[i]) && bad++ < 5) {
      ADD_FAILURE() << what << " [" << i << "]: " << got[i] << " vs " << want[i];
    }
  }
  EXPECT_EQ(bad, 0u) << what;
}

void expect_f32_conv_matches(const F32Layer& L, const std::string& what) {
  std::vector<float> ref(out_size(L.g), 1.5f), got(out_size(L.g), 1.5f);
  rbd::kernels::conv2d_f32(L.g, L.in.data(), L.w.data(), L.b.data(), ref.data());
  ASSERT_TRUE(rbd::kernels::conv2d_f32_neon(L.g, L.in.data(), L.w.data(), L.b.data(), got.data())) << what;
  expect_same_bits(got, ref, what);
}

TEST(NeonF32Conv, MatchesReferenceBitForBit) {
  if (!kOnAarch64) {
    GTEST_SKIP() << "not aarch64";
  }
  std::mt19937 rng(31u);
  for (const Conv2dGeometry& g : int8_shapes()) {
    expect_f32_conv_matches(random_f32(rng, g), "paper/odd shape " + std::to_string(g.in_channels) + "->" +
                                                    std::to_string(g.out_channels) + " p" + std::to_string(g.padding));
  }
  // More taps (c k k) than the packed-weight buffer holds: weights read from their rows.
  expect_f32_conv_matches(random_f32(rng, geometry(13, 9, 11, 6, 5, 1, 2)), "325 taps");
  expect_f32_conv_matches(random_f32(rng, geometry(33, 6, 21, 5, 3, 1, 1)), "297 taps");
  // Border tiles of every kind: kernels over 8 (gathered vectors), rows
  // narrower than a vector, 5 x 5 with padding 2.
  expect_f32_conv_matches(random_f32(rng, geometry(2, 12, 13, 5, 9, 1, 4)), "9 x 9, pad 4");
  expect_f32_conv_matches(random_f32(rng, geometry(3, 5, 3, 6, 3, 1, 1)), "3 columns, pad 1");
  expect_f32_conv_matches(random_f32(rng, geometry(4, 9, 21, 7, 5, 1, 2)), "5 x 5, pad 2");
  std::uniform_int_distribution<std::uint32_t> ch(1, 19), size(1, 23), kern(1, 5), pad(0, 2);
  for (int trial = 0; trial < 80; ++trial) {
    const std::uint32_t k = kern(rng);
    const std::uint32_t p = pad(rng);
    const std::uint32_t h = size(rng);
    const std::uint32_t w = size(rng);
    if (h + 2 * p < k || w + 2 * p < k) continue;
    expect_f32_conv_matches(random_f32(rng, geometry(ch(rng), h, w, ch(rng), k, 1, p)),
                            "random trial " + std::to_string(trial));
  }
}

// Negative zero kept through skipped border taps: bias -0 and products
// 1 * (-0) give -0 in every output; adding w * (+0) = +0 for a padded tap
// instead of skipping it would give +0.
TEST(NeonF32Conv, NegativeZeroSurvivesPaddedBorder) {
  if (!kOnAarch64) {
    GTEST_SKIP() << "not aarch64";
  }
  for (const std::uint32_t pad : {1u, 2u}) {
    F32Layer L;
    L.g = geometry(3, 7, 9, 5, 3, 1, pad);
    L.in.assign(static_cast<std::size_t>(3) * 7 * 9, -0.0f);
    L.w.assign(static_cast<std::size_t>(5) * 3 * 3 * 3, 1.0f);
    L.b.assign(5, -0.0f);
    expect_f32_conv_matches(L, "negative zero, pad " + std::to_string(pad));
    std::vector<float> ref(out_size(L.g));
    rbd::kernels::conv2d_f32(L.g, L.in.data(), L.w.data(), L.b.data(), ref.data());
    EXPECT_EQ(to_bits(ref[0]), 0x80000000u);  // the case really has -0 outputs
  }
}

TEST(NeonF32Dense, MatchesReferenceBitForBit) {
  if (!kOnAarch64) {
    GTEST_SKIP() << "not aarch64";
  }
  std::mt19937 rng(8u);
  for (const std::uint32_t n_in : {1u, 3u, 4u, 5u, 16u, 33u, 128u, 301u}) {
    for (const std::uint32_t n_out : {1u, 3u, 4u, 7u, 16u, 18u}) {
      std::vector<float> in(n_in), w(static_cast<std::size_t>(n_in) * n_out), b(n_out);
      for (auto& v : in) v = special_value(rng);
      for (auto& v : w) v = special_value(rng);
      for (auto& v : b) v = special_value(rng);
      std::vector<float> ref(n_out), got(n_out);
      rbd::kernels::dense_f32(n_in, n_out, in.data(), w.data(), b.data(), ref.data());
      ASSERT_TRUE(rbd::kernels::dense_f32_neon(n_in, n_out, in.data(), w.data(), b.data(), got.data()));
      expect_same_bits(got, ref, "dense " + std::to_string(n_in) + " x " + std::to_string(n_out));
    }
  }
}

// Every 257th bit pattern (both signs, NaNs, infinities, subnormals) plus
// the specials; shorter runs of the last elements leave a tail of 1 to 3.
TEST(NeonElu, MatchesReferenceOnBitPatterns) {
  if (!kOnAarch64) {
    GTEST_SKIP() << "not aarch64";
  }
  std::vector<float> x;
  for (std::uint64_t u = 0; u <= 0xffffffffu; u += 257u) x.push_back(from_bits(static_cast<std::uint32_t>(u)));
  for (const std::uint32_t u : {0x00000000u, 0x80000000u, 0x00000001u, 0x80000001u, 0x007fffffu, 0x807fffffu,
                                0x7f800000u, 0xff800000u, 0x7fc00000u, 0xffc00000u, 0x7f800001u, 0x7fffffffu,
                                0x42b17218u, 0x42b17217u, 0x42b17219u, 0xc2aeac50u, 0xc2aeac4fu, 0xc2aeac51u,
                                0x3f000000u, 0xbf000000u, 0x7f7fffffu, 0xff7fffffu}) {
    x.push_back(from_bits(u));
  }
  // Around the overflow / underflow bounds and the half-way cases of round_to_int.
  for (std::uint32_t d = 0; d < 4096; ++d) {
    x.push_back(from_bits(0x42b17218u - 2048u + d));
    x.push_back(from_bits(0xc2aeac50u - 2048u + d));
  }
  for (const float alpha : {1.0f, 1.6732632f}) {
    for (const std::size_t keep : {x.size(), std::size_t{4097}, std::size_t{4098}, std::size_t{4099}}) {
      std::vector<float> ref(x.end() - static_cast<std::ptrdiff_t>(keep), x.end());
      std::vector<float> got = ref;
      rbd::kernels::activation_f32(rbd::schema::ActivationKind::Elu, alpha, static_cast<std::uint32_t>(ref.size()),
                                   ref.data());
      ASSERT_TRUE(rbd::kernels::elu_f32_neon(alpha, static_cast<std::uint32_t>(got.size()), got.data()));
      expect_same_bits(got, ref, "elu alpha " + std::to_string(alpha));
    }
  }
}

// ---- selection ----

TEST(NeonSelection, ReportsThePaths) {
  std::printf("[   INFO   ] target aarch64: %s; dot-product instructions in use: %s\n", kOnAarch64 ? "yes" : "no",
              rbd::kernels::neon::dotprod_available() ? "yes" : "no");
  if (!kOnAarch64) {
    EXPECT_FALSE(rbd::kernels::neon::dotprod_available());
  }
}

TEST(NeonSelection, PortableChoiceAndOtherTargetsDecline) {
  std::mt19937 rng(3u);
  const Layer L = random_layer(rng, geometry(4, 6, 6, 4, 3, 1, 1), false);
  F32Layer F = random_f32(rng, L.g);
  std::vector<float> fout(out_size(L.g)), x(5, -1.0f);
  const rbd::KernelChoice before = rbd::kernel_choice();
  rbd::set_kernel_choice(rbd::KernelChoice::kPortable);
  EXPECT_TRUE(conv_dispatch(L).empty());
  EXPECT_TRUE(conv_path(L, Int8Path::kWidening).empty());
  EXPECT_TRUE(conv_path(L, Int8Path::kDotProduct).empty());
  EXPECT_FALSE(rbd::kernels::neon::dotprod_available());
  EXPECT_FALSE(rbd::kernels::conv2d_f32_neon(F.g, F.in.data(), F.w.data(), F.b.data(), fout.data()));
  EXPECT_FALSE(rbd::kernels::dense_f32_neon(4, 1, F.in.data(), F.w.data(), F.b.data(), fout.data()));
  EXPECT_FALSE(rbd::kernels::elu_f32_neon(1.0f, 5, x.data()));
  rbd::set_kernel_choice(before);
  EXPECT_EQ(conv_dispatch(L).empty(), !kOnAarch64);
  EXPECT_EQ(rbd::kernels::elu_f32_neon(1.0f, 5, x.data()), kOnAarch64);
  if (!kOnAarch64) {
    EXPECT_FALSE(rbd::kernels::neon::dotprod_available());
    EXPECT_FALSE(rbd::kernels::conv2d_f32_neon(F.g, F.in.data(), F.w.data(), F.b.data(), fout.data()));
  }
}

}  // namespace
