#include "app/kernel_check.h"

#include "kernels/reference.h"

namespace rbd_firmware {
namespace {

namespace k = rbd::kernels;

// One layer: a convolution (kernel > 0) or a dense layer (kernel 0:
// in_channels inputs, out_channels outputs).
struct LayerShape {
  std::uint16_t in_channels;
  std::uint8_t in_height, in_width, out_channels, kernel, stride, padding;
};

constexpr LayerShape kLayers[] = {
    {3, 28, 28, 16, 3, 1, 0},   // the encoder's conv1
    {16, 12, 12, 32, 3, 1, 0},  // conv3
    {32, 8, 8, 32, 3, 1, 1},    // the decoder's dconv1
    {16, 16, 16, 3, 5, 1, 0},   // dconv3 on a smaller input
    {120, 0, 0, 84, 0, 0, 0},   // fc2
    {84, 0, 0, 6, 0, 0, 0},     // fc3
    {5, 7, 9, 7, 3, 1, 2},      // odd sizes, 45 taps
    {3, 5, 6, 5, 5, 1, 4},      // padding beyond the kernel: outputs with no tap inside
    {7, 9, 11, 9, 1, 1, 0},     // 1 x 1, 7 taps, odd width
    {2, 3, 3, 1, 3, 1, 0},      // a single output
    {1, 4, 4, 2, 2, 1, 0},      // exactly one quad of taps
    {1, 3, 3, 2, 1, 1, 0},      // one tap: the portable kernel
    {32, 4, 4, 17, 4, 1, 3},    // 512 taps, the DSP path's limit
    {33, 4, 4, 2, 4, 1, 0},     // 528 taps: the portable kernel
    {4, 9, 9, 6, 3, 2, 1},      // stride 2: the portable kernel
    {7, 0, 0, 5, 0, 0, 0},      // dense, 7 inputs, odd outputs
    {3, 0, 0, 1, 0, 0, 0},      // dense, 3 inputs: the portable kernel
    {600, 0, 0, 3, 0, 0, 0},    // dense over 512 inputs: the portable kernel
};

// Whether the DSP kernel takes the layer (arm_dsp.cpp's limits).
bool dsp_takes(const LayerShape& s) noexcept {
#if defined(__ARM_FEATURE_DSP) && defined(__ARM_ARCH_PROFILE) && (__ARM_ARCH_PROFILE == 'M')
  const std::uint32_t taps = s.kernel == 0u ? s.in_channels : std::uint32_t{s.in_channels} * s.kernel * s.kernel;
  return (s.kernel == 0u || s.stride == 1u) && taps >= 4u && taps <= 512u;
#else
  static_cast<void>(s);
  return false;
#endif
}

struct Random {
  std::uint32_t state;
  std::uint32_t next() noexcept {  // xorshift32
    state ^= state << 13u;
    state ^= state >> 17u;
    state ^= state << 5u;
    return state;
  }
  // In [lo, lo + span).
  std::int32_t in(std::int32_t lo, std::uint32_t span) noexcept { return lo + static_cast<std::int32_t>(next() % span); }
  void fill(std::int8_t* p, std::uint32_t n, std::int32_t lo, std::uint32_t span) noexcept {
    for (std::uint32_t i = 0; i < n; ++i) {
      p[i] = static_cast<std::int8_t>(in(lo, span));
    }
  }
};

struct Fnv {
  std::uint64_t hash = 0xcbf29ce484222325ull;
  void add(const std::int8_t* p, std::uint32_t n) noexcept {
    for (std::uint32_t i = 0; i < n; ++i) {
      hash ^= static_cast<std::uint8_t>(p[i]);
      hash *= 0x100000001b3ull;
    }
  }
};

std::uint32_t log2_floor(std::uint32_t v) noexcept {
  std::uint32_t r = 0;
  while (v > 1u) {
    v >>= 1u;
    ++r;
  }
  return r;
}

// Scratch layout of one layer: input, weights, bias, multipliers, shifts,
// the reference's output, the target's output.
struct LayerData {
  std::int8_t* in;
  std::int8_t* w;
  std::int32_t* b;
  std::int32_t* multiplier;
  std::uint8_t* shift;
  std::int8_t* ref;
  std::int8_t* got;
};

constexpr std::size_t align4(std::size_t n) noexcept { return (n + 3u) & ~std::size_t{3}; }

// Runs one layer both ways; false if it does not fit the scratch.
bool run_layer(const LayerShape& s, Random& rng, std::uint8_t* scratch, std::size_t bytes, Fnv& expected,
               Fnv& got) noexcept {
  const bool dense = s.kernel == 0u;
  const k::Conv2dGeometry g{s.in_channels,
                            s.in_height,
                            s.in_width,
                            s.out_channels,
                            dense ? 0u : (std::uint32_t{s.in_height} + 2u * s.padding - s.kernel) / s.stride + 1u,
                            dense ? 0u : (std::uint32_t{s.in_width} + 2u * s.padding - s.kernel) / s.stride + 1u,
                            s.kernel,
                            s.stride,
                            s.padding};
  const std::uint32_t n_in = dense ? g.in_channels : g.in_channels * g.in_height * g.in_width;
  const std::uint32_t taps = dense ? g.in_channels : g.in_channels * g.kernel * g.kernel;
  const std::uint32_t n_out = dense ? g.out_channels : g.out_channels * g.out_height * g.out_width;
  const std::size_t n_w = static_cast<std::size_t>(taps) * g.out_channels;
  const std::size_t need = align4(n_in) + align4(n_w) + 9u * g.out_channels + 3u + 2u * align4(n_out);
  if (need > bytes) {
    return false;
  }
  std::uint8_t* p = scratch;
  LayerData d{};
  d.b = static_cast<std::int32_t*>(static_cast<void*>(p));
  d.multiplier = d.b + g.out_channels;
  p += 8u * g.out_channels;
  d.in = static_cast<std::int8_t*>(static_cast<void*>(p));
  d.w = d.in + align4(n_in);
  d.ref = d.w + align4(n_w);
  d.got = d.ref + align4(n_out);
  d.shift = static_cast<std::uint8_t*>(static_cast<void*>(d.got + align4(n_out)));
  rng.fill(d.in, n_in, -128, 256);
  rng.fill(d.w, static_cast<std::uint32_t>(n_w), -127, 255);
  const std::uint32_t base_shift = 36u + log2_floor(taps) / 2u;
  for (std::uint32_t o = 0; o < g.out_channels; ++o) {
    d.b[o] = rng.in(-65536, 131072);
    d.multiplier[o] = rng.in(1 << 29, 1u << 29);
    d.shift[o] = static_cast<std::uint8_t>(base_shift + rng.next() % 3u);
  }
  const std::int32_t zp_in = rng.in(-128, 256);
  const std::int32_t zp_out = rng.in(-128, 256);
  for (std::uint32_t i = 0; i < n_out; ++i) {
    d.ref[i] = 0x55;
    d.got[i] = static_cast<std::int8_t>(-86);  // 0xaa: an output left unwritten differs
  }
  bool took = false;
  if (dense) {
    k::dense_i8(n_in, g.out_channels, d.in, zp_in, d.w, d.b, d.multiplier, d.shift, zp_out, d.ref);
    took = k::dense_i8_dsp(n_in, g.out_channels, d.in, zp_in, d.w, d.b, d.multiplier, d.shift, zp_out, d.got);
    if (!took) {
      k::dense_i8_fast(n_in, g.out_channels, d.in, zp_in, d.w, d.b, d.multiplier, d.shift, zp_out, d.got);
    }
  } else {
    k::conv2d_i8(g, d.in, zp_in, d.w, d.b, d.multiplier, d.shift, zp_out, d.ref);
    took = k::conv2d_i8_dsp(g, d.in, zp_in, d.w, d.b, d.multiplier, d.shift, zp_out, d.got);
    if (!took) {
      k::conv2d_i8_fast(g, d.in, zp_in, d.w, d.b, d.multiplier, d.shift, zp_out, d.got);
    }
  }
  const std::int8_t expect_took[1] = {static_cast<std::int8_t>(dsp_takes(s) ? 1 : 0)};
  const std::int8_t did_take[1] = {static_cast<std::int8_t>(took ? 1 : 0)};
  expected.add(d.ref, n_out);
  expected.add(expect_took, 1u);
  got.add(d.got, n_out);
  got.add(did_take, 1u);
  return true;
}

}  // namespace

rbd_golden::Check kernel_check(std::uint8_t* scratch, std::size_t scratch_bytes) noexcept {
  Random rng{0x9e3779b9u};
  Fnv expected;
  Fnv got;
  rbd::Status status = rbd::Status::kOk;
  for (const LayerShape& s : kLayers) {
    if (!run_layer(s, rng, scratch, scratch_bytes, expected, got)) {
      status = rbd::Status::kInvalidArgument;
    }
  }
  return {"int8 kernels vs reference (18 layers)", expected.hash, {got.hash, status}};
}

}  // namespace rbd_firmware
