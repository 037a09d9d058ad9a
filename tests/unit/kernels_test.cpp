// The fast int8 and float32 convolutions against the reference loop nests,
// bit for bit, on random layers of every geometry the fast paths take (and
// some they hand back to the reference): int8 weights, zero points and
// inputs at the extremes the model verifier allows; float32 values with
// signed zeros and subnormals.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstring>
#include <limits>
#include <random>
#include <type_traits>
#include <vector>

#include "kernels/reference.h"
#include "rbd/network.h"

namespace {

using rbd::kernels::Conv2dGeometry;

struct Layer {
  Conv2dGeometry g{};
  std::vector<std::int8_t> in, w;
  std::vector<std::int32_t> b, multiplier;
  std::vector<std::uint8_t> shift;
  std::int32_t zp_in = 0, zp_out = 0;
};

// A layer within the verifier's bounds: weights in [-127, 127] (some zero),
// |bias| + fan_in * 127 * 255 <= INT32_MAX, shifts in [1, 62].
Layer random_layer(std::mt19937& rng, std::uint32_t c_in, std::uint32_t h, std::uint32_t w, std::uint32_t c_out,
                   std::uint32_t k, std::uint32_t stride, std::uint32_t pad, bool extreme) {
  Layer L;
  L.g.in_channels = c_in;
  L.g.in_height = h;
  L.g.in_width = w;
  L.g.out_channels = c_out;
  L.g.kernel = k;
  L.g.stride = stride;
  L.g.padding = pad;
  L.g.out_height = (h + 2 * pad - k) / stride + 1;
  L.g.out_width = (w + 2 * pad - k) / stride + 1;
  std::uniform_int_distribution<int> i8(-128, 127), w8(-127, 127), zero(0, 4);
  L.in.resize(static_cast<std::size_t>(c_in) * h * w);
  for (auto& v : L.in) v = static_cast<std::int8_t>(extreme ? (zero(rng) < 2 ? -128 : 127) : i8(rng));
  L.w.resize(static_cast<std::size_t>(c_out) * c_in * k * k);
  for (auto& v : L.w) {
    v = static_cast<std::int8_t>(extreme ? (zero(rng) < 2 ? -127 : 127) : (zero(rng) == 0 ? 0 : w8(rng)));
  }
  const std::int64_t fan_in = static_cast<std::int64_t>(c_in) * k * k;
  const std::int64_t headroom = std::int64_t{2147483647} - fan_in * 127 * 255;
  std::uniform_int_distribution<std::int64_t> bias(-std::min<std::int64_t>(headroom, 1 << 20),
                                                   std::min<std::int64_t>(headroom, 1 << 20));
  std::uniform_int_distribution<std::int32_t> mult(1 << 29, 2147483647);
  std::uniform_int_distribution<int> sh(20, 40);
  for (std::uint32_t o = 0; o < c_out; ++o) {
    L.b.push_back(static_cast<std::int32_t>(extreme ? (o % 2 ? headroom : -headroom) : bias(rng)));
    L.multiplier.push_back(mult(rng));
    L.shift.push_back(static_cast<std::uint8_t>(sh(rng)));
  }
  L.zp_in = extreme ? (zero(rng) < 2 ? -128 : 127) : i8(rng);
  L.zp_out = i8(rng);
  return L;
}

std::vector<std::int8_t> run(const Layer& L, bool fast) {
  std::vector<std::int8_t> out(static_cast<std::size_t>(L.g.out_channels) * L.g.out_height * L.g.out_width, 0x55);
  auto* f = fast ? &rbd::kernels::conv2d_i8_portable : &rbd::kernels::conv2d_i8;
  f(L.g, L.in.data(), L.zp_in, L.w.data(), L.b.data(), L.multiplier.data(), L.shift.data(), L.zp_out, out.data());
  return out;
}

using ConvI8 = bool (*)(const Conv2dGeometry&, const std::int8_t*, std::int32_t, const std::int8_t*,
                        const std::int32_t*, const std::int32_t*, const std::uint8_t*, std::int32_t,
                        std::int8_t*) noexcept;

// An optional kernel's output, or an empty vector when it declines the
// layer (other CPU or target, stride, size).
std::vector<std::int8_t> run_optional(const Layer& L, ConvI8 kernel) {
  std::vector<std::int8_t> out(static_cast<std::size_t>(L.g.out_channels) * L.g.out_height * L.g.out_width, 0x55);
  if (!kernel(L.g, L.in.data(), L.zp_in, L.w.data(), L.b.data(), L.multiplier.data(), L.shift.data(), L.zp_out,
              out.data())) {
    out.clear();
  }
  return out;
}

bool avx2_available() {
  return (rbd::kernels::x86_cpu_features() & rbd::kernels::kX86Avx2) != 0u &&
         rbd::kernel_choice() != rbd::KernelChoice::kPortable;
}

TEST(FastConvI8, MatchesTheReferenceOnRandomLayers) {
  std::mt19937 rng(2026);
  int layers = 0;
  for (int trial = 0; trial < 300; ++trial) {
    std::uniform_int_distribution<std::uint32_t> ch(1, 9), k(1, 5), pad(0, 2), stride(1, 2), size(1, 30);
    const std::uint32_t kk = k(rng), p = pad(rng);
    const std::uint32_t h = std::max(size(rng), kk), w = std::max(size(rng), kk);  // room for one output
    const Layer L = random_layer(rng, ch(rng), h, w, ch(rng), kk, trial % 4 == 0 ? stride(rng) : 1u, p,
                                 trial % 5 == 0);
    ASSERT_EQ(run(L, true), run(L, false))
        << "layer " << trial << ": " << L.g.in_channels << "x" << h << "x" << w << " -> " << L.g.out_channels
        << ", kernel " << kk << ", stride " << L.g.stride << ", padding " << p;
    ++layers;
  }
  EXPECT_EQ(layers, 300);
}

TEST(FastConvI8, MatchesTheReferenceOnThePaperLayers) {
  // The encoder's and decoder's convolutions (docs/model-format.md), at the
  // extremes of the accumulator bound and with random values.
  struct Shape {
    std::uint32_t c_in, h, w, c_out, pad;
  };
  const Shape shapes[] = {{3, 28, 28, 16, 0},  {16, 26, 26, 16, 0}, {16, 12, 12, 32, 0}, {32, 10, 10, 32, 0},
                          {32, 8, 8, 32, 1},   {32, 16, 16, 16, 1}, {16, 32, 32, 16, 0}, {16, 30, 30, 3, 0}};
  std::mt19937 rng(7);
  for (const Shape& s : shapes) {
    for (bool extreme : {false, true}) {
      const Layer L = random_layer(rng, s.c_in, s.h, s.w, s.c_out, 3, 1, s.pad, extreme);
      EXPECT_EQ(run(L, true), run(L, false)) << s.c_in << "x" << s.h << "x" << s.w << " pad " << s.pad
                                              << (extreme ? " extreme" : "");
    }
  }
}

TEST(FastConvI8, WideInputsTakeTheOtherPaths) {
  std::mt19937 rng(11);
  // Unpadded but wider than a four-channel block (the padded path takes it),
  // and wider than all 512 accumulators (the reference takes it).
  for (std::uint32_t width : {200u, 700u}) {
    for (std::uint32_t pad : {0u, 1u}) {
      const Layer L = random_layer(rng, 2, 3, width, 5, 3, 1, pad, false);
      EXPECT_EQ(run(L, true), run(L, false)) << width << " wide, padding " << pad;
    }
  }
}

// The AVX-512 kernels run where the CPU has AVX-512 with VNNI and VBMI (the
// reference machine does), the AVX2 ones where it has AVX2; elsewhere these
// tests check that they decline every layer.
void check_random_layers(ConvI8 kernel, bool available, const char* name) {
  std::mt19937 rng(2027);
  int taken = 0;
  for (int trial = 0; trial < 400; ++trial) {
    std::uniform_int_distribution<std::uint32_t> ch(1, 40), k(1, 4), pad(0, 2), size(1, 34);
    const std::uint32_t kk = trial % 25 == 0 ? 5u : k(rng), p = pad(rng);
    const std::uint32_t h = std::max(size(rng), kk), w = std::max(size(rng), kk);
    const Layer L = random_layer(rng, ch(rng), h, w, ch(rng), kk, trial % 10 == 0 ? 2u : 1u, p, trial % 5 == 0);
    const std::vector<std::int8_t> fast = run_optional(L, kernel);
    if (fast.empty()) {
      continue;
    }
    ++taken;
    ASSERT_EQ(fast, run(L, false)) << name << ", layer " << trial << ": " << L.g.in_channels << "x" << h << "x" << w
                                   << " -> " << L.g.out_channels << ", kernel " << kk << ", padding " << p;
  }
  if (available) {
    EXPECT_GT(taken, 250) << "the " << name << " path should take most of these layers";
  } else {
    EXPECT_EQ(taken, 0) << name;
  }
}

void check_paper_layers(ConvI8 kernel, bool available, const char* name) {
  struct Shape {
    std::uint32_t c_in, h, w, c_out, pad;
  };
  const Shape shapes[] = {{3, 28, 28, 16, 0},  {16, 26, 26, 16, 0}, {16, 12, 12, 32, 0}, {32, 10, 10, 32, 0},
                          {32, 8, 8, 32, 1},   {32, 16, 16, 16, 1}, {16, 32, 32, 16, 0}, {16, 30, 30, 3, 0}};
  std::mt19937 rng(8);
  for (const Shape& s : shapes) {
    for (bool extreme : {false, true}) {
      const Layer L = random_layer(rng, s.c_in, s.h, s.w, s.c_out, 3, 1, s.pad, extreme);
      const std::vector<std::int8_t> fast = run_optional(L, kernel);
      EXPECT_EQ(fast.empty(), !available) << name << ": " << s.c_in << "x" << s.h << "x" << s.w;
      if (!fast.empty()) {
        EXPECT_EQ(fast, run(L, false)) << name << ": " << s.c_in << "x" << s.h << "x" << s.w << " pad " << s.pad
                                       << (extreme ? " extreme" : "");
      }
    }
  }
  // Stride 2 and a layer larger than the kernel's stack buffers go elsewhere.
  EXPECT_TRUE(run_optional(random_layer(rng, 4, 12, 12, 4, 3, 2, 0, false), kernel).empty()) << name;
  EXPECT_TRUE(run_optional(random_layer(rng, 64, 24, 24, 4, 3, 1, 0, false), kernel).empty()) << name;
}

TEST(Avx512ConvI8, MatchesTheReferenceOnRandomLayers) {
  check_random_layers(&rbd::kernels::conv2d_i8_avx512, rbd::kernels::avx512_available(), "AVX-512");
}

TEST(Avx512ConvI8, MatchesTheReferenceOnThePaperLayersAndDeclinesStrides) {
  check_paper_layers(&rbd::kernels::conv2d_i8_avx512, rbd::kernels::avx512_available(), "AVX-512");
}

TEST(Avx2ConvI8, MatchesTheReferenceOnRandomLayers) {
  check_random_layers(&rbd::kernels::conv2d_i8_avx2, avx2_available(), "AVX2");
}

TEST(Avx2ConvI8, MatchesTheReferenceOnThePaperLayersAndDeclinesStrides) {
  check_paper_layers(&rbd::kernels::conv2d_i8_avx2, avx2_available(), "AVX2");
}

// Where the CPU has AVX-VNNI the tests above run its byte dot products;
// KernelChoice::kAvx2 asks for the 16-bit multiplies of plain AVX2.
TEST(Avx2ConvI8, WithoutAvxVnniMatchesTheReference) {
  rbd::set_kernel_choice(rbd::KernelChoice::kAvx2);
  check_random_layers(&rbd::kernels::conv2d_i8_avx2, avx2_available(), "AVX2 without AVX-VNNI");
  check_paper_layers(&rbd::kernels::conv2d_i8_avx2, avx2_available(), "AVX2 without AVX-VNNI");
  rbd::set_kernel_choice(rbd::KernelChoice::kAuto);
}

// Dense layers (both outputs) and activation tables, against the reference.
TEST(Avx512DenseI8, MatchesTheReference) {
  std::mt19937 rng(31);
  std::uniform_int_distribution<int> i8(-128, 127), w8(-127, 127);
  std::uniform_real_distribution<float> scale(1e-4f, 1.0f);
  int taken = 0;
  int taken2 = 0;
  for (std::uint32_t n_in : {1u, 5u, 15u, 16u, 17u, 63u, 64u, 65u, 84u, 120u, 512u, 1024u, 1025u}) {
    for (bool extreme : {false, true}) {
      const std::uint32_t n_out = 1 + n_in % 13;
      std::vector<std::int8_t> in(n_in), w(static_cast<std::size_t>(n_in) * n_out);
      for (auto& v : in) v = static_cast<std::int8_t>(extreme ? (i8(rng) < 0 ? -128 : 127) : i8(rng));
      for (auto& v : w) v = static_cast<std::int8_t>(extreme ? (w8(rng) < 0 ? -127 : 127) : w8(rng));
      const std::int32_t zp_in = extreme ? (n_in % 2 ? 127 : -128) : i8(rng);
      const std::int64_t headroom = std::int64_t{2147483647} - std::int64_t{n_in} * 127 * 255;
      std::vector<std::int32_t> b(n_out), multiplier(n_out);
      std::vector<std::uint8_t> shift(n_out);
      std::vector<float> sc(n_out);
      for (std::uint32_t o = 0; o < n_out; ++o) {
        b[o] = static_cast<std::int32_t>(o % 2 ? headroom : -headroom);
        multiplier[o] = (1 << 30) + static_cast<std::int32_t>(o) * 7919;
        shift[o] = static_cast<std::uint8_t>(20 + o);
        sc[o] = scale(rng);
      }
      const std::int32_t zp_out = i8(rng);
      std::vector<std::int8_t> ref(n_out, 0x55), got(n_out, 0x55);
      std::vector<float> ref_f(n_out, 1.5f), got_f(n_out, 1.5f);
      rbd::kernels::dense_i8(n_in, n_out, in.data(), zp_in, w.data(), b.data(), multiplier.data(), shift.data(),
                             zp_out, ref.data());
      rbd::kernels::dense_i8_to_f32(n_in, n_out, in.data(), zp_in, w.data(), b.data(), sc.data(), ref_f.data());
      std::vector<std::int8_t> got2(n_out, 0x55);
      const bool a2 = rbd::kernels::dense_i8_avx2(n_in, n_out, in.data(), zp_in, w.data(), b.data(),
                                                  multiplier.data(), shift.data(), zp_out, got2.data());
      EXPECT_EQ(a2, avx2_available() && n_in <= 1024u) << n_in << " inputs";
      if (a2) {
        ++taken2;
        EXPECT_EQ(got2, ref) << "AVX2, " << n_in << " inputs" << (extreme ? ", extreme" : "");
      }
      const bool a = rbd::kernels::dense_i8_avx512(n_in, n_out, in.data(), zp_in, w.data(), b.data(),
                                                   multiplier.data(), shift.data(), zp_out, got.data());
      const bool f = rbd::kernels::dense_i8_to_f32_avx512(n_in, n_out, in.data(), zp_in, w.data(), b.data(),
                                                          sc.data(), got_f.data());
      ASSERT_EQ(a, f);
      EXPECT_EQ(a, rbd::kernels::avx512_available() && n_in <= 1024u) << n_in << " inputs";
      if (a) {
        ++taken;
        EXPECT_EQ(got, ref) << n_in << " inputs" << (extreme ? ", extreme" : "");
        EXPECT_EQ(0, std::memcmp(got_f.data(), ref_f.data(), n_out * sizeof(float))) << n_in << " inputs";
      }
    }
  }
  EXPECT_EQ(taken, rbd::kernels::avx512_available() ? 24 : 0);
  EXPECT_EQ(taken2, avx2_available() ? 24 : 0);
}

TEST(Avx512LookupI8, MatchesTheReference) {
  std::mt19937 rng(32);
  std::uniform_int_distribution<int> i8(-128, 127);
  std::vector<std::int8_t> table(256);
  for (auto& v : table) v = static_cast<std::int8_t>(i8(rng));
  for (std::uint32_t n : {1u, 31u, 32u, 33u, 63u, 64u, 65u, 256u, 10816u}) {
    std::vector<std::int8_t> x(n + 64);  // the bytes past n must not change
    for (std::uint32_t i = 0; i < x.size(); ++i) x[i] = static_cast<std::int8_t>(i < 256 ? i - 128 : i8(rng));
    std::vector<std::int8_t> ref = x, got = x;
    rbd::kernels::lookup_i8(n, table.data(), ref.data());
    const bool taken = rbd::kernels::lookup_i8_avx512(n, table.data(), got.data());
    EXPECT_EQ(taken, rbd::kernels::avx512_available());
    if (taken) {
      EXPECT_EQ(got, ref) << n << " values";
    }
    std::vector<std::int8_t> got2 = x;
    const bool taken2 = rbd::kernels::lookup_i8_avx2(n, table.data(), got2.data());
    EXPECT_EQ(taken2, avx2_available());
    if (taken2) {
      EXPECT_EQ(got2, ref) << "AVX2, " << n << " values";
    }
  }
}

// The dispatching kernel the network runs gives the reference's bits too.
TEST(FastConvI8, DispatchMatchesTheReference) {
  std::mt19937 rng(9);
  for (int trial = 0; trial < 40; ++trial) {
    const Layer L = random_layer(rng, 1 + trial % 17, 20, 18, 1 + trial % 7, 3, 1 + trial % 2, trial % 3, trial % 4 == 0);
    std::vector<std::int8_t> out(static_cast<std::size_t>(L.g.out_channels) * L.g.out_height * L.g.out_width, 0x55);
    rbd::kernels::conv2d_i8_fast(L.g, L.in.data(), L.zp_in, L.w.data(), L.b.data(), L.multiplier.data(),
                                 L.shift.data(), L.zp_out, out.data());
    ASSERT_EQ(out, run(L, false)) << "layer " << trial;
  }
}

// ---- float32 ----

struct LayerF32 {
  Conv2dGeometry g{};
  std::vector<float> in, w, b;
};

float special_or_random(std::mt19937& rng, bool specials) {
  std::uniform_real_distribution<float> u(-2.0f, 2.0f);
  std::uniform_int_distribution<int> pick(0, 9);
  if (specials) {
    switch (pick(rng)) {
      case 0: return 0.0f;
      case 1: return -0.0f;
      case 2: return std::numeric_limits<float>::denorm_min() * static_cast<float>(pick(rng) + 1);
      case 3: return -std::numeric_limits<float>::min() * 0.5f;
      default: break;
    }
  }
  return u(rng);
}

LayerF32 random_layer_f32(std::mt19937& rng, std::uint32_t c_in, std::uint32_t h, std::uint32_t w,
                          std::uint32_t c_out, std::uint32_t k, std::uint32_t stride, std::uint32_t pad,
                          bool specials) {
  LayerF32 L;
  L.g = Conv2dGeometry{c_in, h, w, c_out, (h + 2 * pad - k) / stride + 1, (w + 2 * pad - k) / stride + 1,
                       k, stride, pad};
  L.in.resize(static_cast<std::size_t>(c_in) * h * w);
  for (auto& v : L.in) v = special_or_random(rng, specials);
  L.w.resize(static_cast<std::size_t>(c_out) * c_in * k * k);
  for (auto& v : L.w) v = special_or_random(rng, specials);
  for (std::uint32_t o = 0; o < c_out; ++o) L.b.push_back(specials && o % 2 ? -0.0f : special_or_random(rng, false));
  return L;
}

// Output bit patterns (so that -0 and +0 differ).
std::vector<std::uint32_t> run_f32(const LayerF32& L, bool fast) {
  std::vector<float> out(static_cast<std::size_t>(L.g.out_channels) * L.g.out_height * L.g.out_width, 1234.5f);
  (fast ? rbd::kernels::conv2d_f32_fast : rbd::kernels::conv2d_f32)(L.g, L.in.data(), L.w.data(), L.b.data(),
                                                                    out.data());
  std::vector<std::uint32_t> bits(out.size());
  std::memcpy(bits.data(), out.data(), out.size() * sizeof(float));
  return bits;
}

TEST(FastConvF32, MatchesTheReferenceBitForBit) {
  std::mt19937 rng(99);
  for (int trial = 0; trial < 300; ++trial) {
    std::uniform_int_distribution<std::uint32_t> ch(1, 9), k(1, 5), pad(0, 2), stride(1, 2), size(1, 30);
    const std::uint32_t kk = k(rng), p = pad(rng);
    const std::uint32_t h = std::max(size(rng), kk), w = std::max(size(rng), kk);
    const LayerF32 L = random_layer_f32(rng, ch(rng), h, w, ch(rng), kk, trial % 4 == 0 ? stride(rng) : 1u, p,
                                        trial % 3 == 0);
    ASSERT_EQ(run_f32(L, true), run_f32(L, false))
        << "layer " << trial << ": " << L.g.in_channels << "x" << h << "x" << w << " -> " << L.g.out_channels
        << ", kernel " << kk << ", stride " << L.g.stride << ", padding " << p;
  }
  // The paper's layers, and the wide fallbacks.
  const std::uint32_t shapes[][5] = {{3, 28, 28, 16, 0}, {16, 26, 26, 16, 0}, {32, 8, 8, 32, 1},
                                     {32, 16, 16, 16, 1}, {16, 30, 30, 3, 0}, {2, 3, 200, 5, 0},
                                     {2, 3, 700, 5, 1}};
  for (const auto& s : shapes) {
    for (bool specials : {false, true}) {
      const LayerF32 L = random_layer_f32(rng, s[0], s[1], s[2], s[3], 3, 1, s[4], specials);
      EXPECT_EQ(run_f32(L, true), run_f32(L, false)) << s[0] << "x" << s[1] << "x" << s[2] << " pad " << s[4];
    }
  }
}

// Max-pool and up-sampling: the fast loops give the reference's values bit
// for bit, for int8 and for float32 (with signed zeros and NaNs, whose
// result depends on the order of the comparisons), on every size, stride
// and factor the verifier admits in a small range.
template <typename T>
std::vector<T> random_tensor(std::mt19937& rng, std::size_t n) {
  std::vector<T> v(n);
  std::uniform_int_distribution<int> q(-128, 127);
  for (std::size_t i = 0; i < n; ++i) {
    const int r = q(rng);
    if constexpr (std::is_same_v<T, float>) {
      v[i] = r == 0 ? -0.0f : (r == 1 ? std::numeric_limits<float>::quiet_NaN() : 0.25f * static_cast<float>(r % 9));
    } else {
      v[i] = static_cast<T>(r % 7);  // ties, so the first of equal values must win
    }
  }
  return v;
}

template <typename T>
void check_rearrangements(std::uint32_t seed) {
  std::mt19937 rng(seed);
  for (int trial = 0; trial < 60; ++trial) {
    const std::uint32_t c = 1 + rng() % 5, h = 2 + rng() % 13, w = 2 + rng() % 13;
    const std::uint32_t size = 1 + rng() % 3, stride = 1 + rng() % 3;
    const std::uint32_t sz = trial % 3 == 0 ? 2u : (size <= h && size <= w ? size : 1u);
    const std::uint32_t st = trial % 3 == 0 ? 2u : stride;
    const std::uint32_t oh = (h - sz) / st + 1, ow = (w - sz) / st + 1;
    const std::vector<T> in = random_tensor<T>(rng, static_cast<std::size_t>(c) * h * w);
    std::vector<T> a(static_cast<std::size_t>(c) * oh * ow), b(a.size());
    rbd::kernels::maxpool2d(c, h, w, sz, st, oh, ow, in.data(), a.data());
    rbd::kernels::maxpool2d_fast(c, h, w, sz, st, oh, ow, in.data(), b.data());
    ASSERT_EQ(std::memcmp(a.data(), b.data(), a.size() * sizeof(T)), 0) << trial << " pool " << sz << "/" << st;
    const std::uint32_t factor = 1 + rng() % 4;
    std::vector<T> u(static_cast<std::size_t>(c) * h * w * factor * factor), v(u.size());
    rbd::kernels::upsample_nearest(c, h, w, factor, in.data(), u.data());
    rbd::kernels::upsample_nearest_fast(c, h, w, factor, in.data(), v.data());
    ASSERT_EQ(std::memcmp(u.data(), v.data(), u.size() * sizeof(T)), 0) << trial << " factor " << factor;
  }
}

TEST(Rearrangement, FastMaxPoolAndUpsamplingMatchTheReference) {
  check_rearrangements<std::int8_t>(21);
  check_rearrangements<float>(22);
}

}  // namespace
