// The x86-64 kernels (AVX-512F float32: x86_f32.cpp; AVX2 int8:
// x86_avx2.cpp) against the reference kernels, bit for bit. On a CPU or
// target without the instructions the kernels must decline (return false)
// and the dispatching kernels must still give the reference's bits; where
// the CPU has them, the kernels must accept the paper's layers.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "kernels/reference.h"
#include "rbd/network.h"

namespace {

using rbd::kernels::Conv2dGeometry;

bool has(unsigned feature) { return (rbd::kernels::x86_cpu_features() & feature) != 0u; }

std::vector<std::uint32_t> bits_of(const std::vector<float>& v) {
  std::vector<std::uint32_t> bits(v.size());
  std::memcpy(bits.data(), v.data(), v.size() * sizeof(float));
  return bits;
}

float random_float(std::mt19937& rng, bool specials) {
  std::uniform_real_distribution<float> u(-2.0f, 2.0f);
  if (specials) {
    switch (rng() % 8) {
      case 0: return 0.0f;
      case 1: return -0.0f;
      case 2: return std::numeric_limits<float>::denorm_min() * static_cast<float>(rng() % 5 + 1);
      default: break;
    }
  }
  return u(rng);
}

std::vector<float> random_floats(std::mt19937& rng, std::size_t n, bool specials) {
  std::vector<float> v(n);
  for (auto& x : v) x = random_float(rng, specials);
  return v;
}

// ---- float32 convolution ----

struct ConvF32 {
  Conv2dGeometry g{};
  std::vector<float> in, w, b;
};

ConvF32 conv_layer(std::mt19937& rng, std::uint32_t c_in, std::uint32_t h, std::uint32_t w, std::uint32_t c_out,
                   std::uint32_t k, std::uint32_t pad, bool specials) {
  ConvF32 L;
  L.g = Conv2dGeometry{c_in, h, w, c_out, h + 2 * pad - k + 1, w + 2 * pad - k + 1, k, 1, pad};
  L.in = random_floats(rng, static_cast<std::size_t>(c_in) * h * w, specials);
  L.w = random_floats(rng, static_cast<std::size_t>(c_out) * c_in * k * k, specials);
  for (std::uint32_t o = 0; o < c_out; ++o) L.b.push_back(specials && o % 2 ? -0.0f : random_float(rng, false));
  return L;
}

std::vector<float> conv_reference(const ConvF32& L) {
  std::vector<float> out(static_cast<std::size_t>(L.g.out_channels) * L.g.out_height * L.g.out_width, 1234.5f);
  rbd::kernels::conv2d_f32(L.g, L.in.data(), L.w.data(), L.b.data(), out.data());
  return out;
}

TEST(X86ConvF32, MatchesTheReferenceOrDeclines) {
  std::mt19937 rng(5);
  int accepted = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const std::uint32_t k = 1 + rng() % 5, pad = rng() % 3;
    const std::uint32_t h = k + rng() % 34, w = k + rng() % 40;
    const ConvF32 L = conv_layer(rng, 1 + rng() % 20, h, w, 1 + rng() % 11, k, pad, trial % 2 == 0);
    std::vector<float> out(conv_reference(L).size(), 1234.5f);
    if (rbd::kernels::conv2d_f32_x86(L.g, L.in.data(), L.w.data(), L.b.data(), out.data())) {
      ++accepted;
      ASSERT_EQ(bits_of(out), bits_of(conv_reference(L)))
          << "layer " << trial << ": " << L.g.in_channels << "x" << h << "x" << w << " -> " << L.g.out_channels
          << ", kernel " << k << ", padding " << pad;
    }
  }
  if (has(rbd::kernels::kX86Avx512F)) {
    EXPECT_GT(accepted, 300);
  } else {
    EXPECT_EQ(accepted, 0);
  }
}

TEST(X86ConvF32, TakesThePaperLayersAndDeclinesWhatItCannot) {
  std::mt19937 rng(6);
  const std::uint32_t shapes[][6] = {// c_in, h, w, c_out, kernel, padding
                                     {3, 28, 28, 16, 3, 0},  {16, 26, 26, 16, 3, 0}, {16, 12, 12, 32, 3, 0},
                                     {32, 10, 10, 32, 3, 0}, {32, 8, 8, 32, 3, 1},   {32, 16, 16, 16, 3, 1},
                                     {16, 32, 32, 16, 3, 0}, {16, 30, 30, 3, 3, 0}};
  for (const auto& s : shapes) {
    for (bool specials : {false, true}) {
      const ConvF32 L = conv_layer(rng, s[0], s[1], s[2], s[3], s[4], s[5], specials);
      std::vector<float> out(conv_reference(L).size(), 1234.5f);
      const bool took = rbd::kernels::conv2d_f32_x86(L.g, L.in.data(), L.w.data(), L.b.data(), out.data());
      EXPECT_EQ(took, has(rbd::kernels::kX86Avx512F)) << s[0] << "x" << s[1] << "x" << s[2];
      if (took) {
        EXPECT_EQ(bits_of(out), bits_of(conv_reference(L))) << s[0] << "x" << s[1] << "x" << s[2];
      }
    }
  }
  // Outside its path: stride 2, a 7 x 7 kernel, rows wider than 128, and
  // more padded rows than its stack buffer holds. The dispatcher still
  // gives the reference's bits.
  ConvF32 strided = conv_layer(rng, 2, 9, 9, 3, 3, 0, false);
  strided.g.stride = 2;
  strided.g.out_height = strided.g.out_width = 4;
  const ConvF32 outside[] = {strided, conv_layer(rng, 2, 9, 9, 3, 7, 0, false), conv_layer(rng, 2, 3, 200, 2, 3, 0, false),
                             conv_layer(rng, 200, 6, 100, 2, 3, 1, false)};
  for (const ConvF32& L : outside) {
    std::vector<float> out(conv_reference(L).size(), 1234.5f);
    EXPECT_FALSE(rbd::kernels::conv2d_f32_x86(L.g, L.in.data(), L.w.data(), L.b.data(), out.data()));
    rbd::kernels::conv2d_f32_fast(L.g, L.in.data(), L.w.data(), L.b.data(), out.data());
    EXPECT_EQ(bits_of(out), bits_of(conv_reference(L)));
  }
}

// The kernel choice turns the kernels off: kNoAvx512, kAvx2 and kPortable decline.
TEST(X86ConvF32, KernelChoiceTurnsItOff) {
  std::mt19937 rng(7);
  const ConvF32 L = conv_layer(rng, 4, 10, 10, 4, 3, 1, false);
  std::vector<float> out(conv_reference(L).size());
  for (rbd::KernelChoice choice : {rbd::KernelChoice::kNoAvx512, rbd::KernelChoice::kAvx2, rbd::KernelChoice::kPortable}) {
    rbd::set_kernel_choice(choice);
    EXPECT_FALSE(rbd::kernels::conv2d_f32_x86(L.g, L.in.data(), L.w.data(), L.b.data(), out.data()));
    EXPECT_FALSE(rbd::kernels::elu_f32_x86(1.0f, 16, out.data()));
    EXPECT_FALSE(rbd::kernels::dense_f32_x86(4, 4, L.in.data(), L.w.data(), L.b.data(), out.data()));
  }
  rbd::set_kernel_choice(rbd::KernelChoice::kAuto);
}

// ---- float32 dense ----

TEST(X86DenseF32, MatchesTheReference) {
  std::mt19937 rng(8);
  const std::uint32_t paper[][2] = {{512, 120}, {120, 84}, {84, 6}, {6, 84}, {84, 120}, {120, 512}};
  for (int trial = 0; trial < 120; ++trial) {
    const std::uint32_t n_in = trial < 6 ? paper[trial][0] : 1 + rng() % 300;
    const std::uint32_t n_out = trial < 6 ? paper[trial][1] : 1 + rng() % 70;
    const bool specials = trial % 2 == 1;
    const std::vector<float> in = random_floats(rng, n_in, specials);
    const std::vector<float> w = random_floats(rng, static_cast<std::size_t>(n_in) * n_out, specials);
    std::vector<float> b = random_floats(rng, n_out, false);
    for (std::uint32_t o = 0; specials && o < n_out; o += 2) b[o] = -0.0f;
    std::vector<float> expected(n_out + 1, 99.0f), got(n_out + 1, 99.0f);  // one past: untouched
    rbd::kernels::dense_f32(n_in, n_out, in.data(), w.data(), b.data(), expected.data());
    const bool took = rbd::kernels::dense_f32_x86(n_in, n_out, in.data(), w.data(), b.data(), got.data());
    ASSERT_EQ(took, has(rbd::kernels::kX86Avx512F));
    if (took) {
      ASSERT_EQ(bits_of(got), bits_of(expected)) << n_in << " -> " << n_out;
    }
    rbd::kernels::dense_f32_fast(n_in, n_out, in.data(), w.data(), b.data(), got.data());
    ASSERT_EQ(bits_of(got), bits_of(expected)) << n_in << " -> " << n_out;
  }
}

// ---- float32 ELU ----

std::vector<float> elu_samples() {
  std::vector<float> v;
  // Every 251st bit pattern: all signs, exponents and many mantissas.
  for (std::uint64_t bits = 0; bits <= 0xFFFFFFFFull; bits += 251u) {
    const auto b = static_cast<std::uint32_t>(bits);
    float f = 0.0f;
    std::memcpy(&f, &b, sizeof f);
    v.push_back(f);
  }
  // The range tests' edges and the specials.
  const float edges[] = {-87.33654f, 88.72283f, -126.0f / 1.442695041f, 0.0f, -0.0f,
                         std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity(),
                         std::numeric_limits<float>::quiet_NaN(), -std::numeric_limits<float>::quiet_NaN(),
                         std::numeric_limits<float>::denorm_min(), -std::numeric_limits<float>::denorm_min(),
                         -std::numeric_limits<float>::min(), -0.34657359f, -0.34657362f, -1.0f, -0.5f};
  for (const float e : edges) {
    v.push_back(e);
    v.push_back(std::nextafter(e, 1.0f));
    v.push_back(std::nextafter(e, -1.0f));
  }
  // Near the half-way points of t = x log2(e), where round_to_int's
  // correction decides: the floats around -(k + 1/2) / log2(e), and every x
  // whose t is exactly half-way.
  int exact = 0;
  for (int k = 0; k <= 126; ++k) {
    float x = -(static_cast<float>(k) + 0.5f) / 1.442695041f;
    for (int step = 0; step < 8; ++step) x = std::nextafter(x, 0.0f);
    for (int step = 0; step < 16; ++step, x = std::nextafter(x, -1.0f)) {
      v.push_back(x);
      exact += x * 1.442695041f == -(static_cast<float>(k) + 0.5f) ? 1 : 0;
    }
  }
  EXPECT_GE(exact, 1);  // rare: x log2(e) rounds to a half-integer for one x in the range
  return v;
}

TEST(X86EluF32, MatchesTheReferenceOnEveryKindOfFloat) {
  const std::vector<float> samples = elu_samples();
  for (const float alpha : {1.0f, 0.7f}) {
    std::vector<float> expected = samples, got = samples;
    // An odd length: the kernel's tail too.
    const auto n = static_cast<std::uint32_t>(samples.size() - (samples.size() % 2 == 0 ? 1 : 0));
    rbd::kernels::activation_f32(rbd::schema::ActivationKind::Elu, alpha, n, expected.data());
    const bool took = rbd::kernels::elu_f32_x86(alpha, n, got.data());
    ASSERT_EQ(took, has(rbd::kernels::kX86Avx512F));
    if (took) {
      const std::vector<std::uint32_t> e = bits_of(expected), g = bits_of(got);
      std::size_t differ = 0, first = 0;
      for (std::size_t i = 0; i < e.size(); ++i) {
        if (e[i] != g[i] && differ++ == 0) first = i;
      }
      EXPECT_EQ(differ, 0u) << "first at x = " << samples[first] << " (alpha " << alpha << ")";
    }
  }
}

}  // namespace
