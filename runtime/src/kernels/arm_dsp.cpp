// int8 kernels for Arm M-profile cores with the DSP extension (Cortex-M4,
// Cortex-M7, and v8-M cores that have it), bit-identical to the reference
// kernels. Built on every target; where the compiler does not define
// __ARM_FEATURE_DSP for an M-profile core (the Cortex-M3, aarch64, x86-64),
// both functions return false and the caller runs the portable kernels
// (fast_i8.cpp, reference_i8.cpp). They return false too, without writing,
// when the kernel choice is KernelChoice::kPortable (rbd/network.h), and for
// layers outside their path: a convolution with a stride other than 1, or
// with fewer than 4 or more than kMaxTaps = 512 weights per output channel
// (C x K x K); a dense layer with fewer than 4 or more than 512 inputs.
//
// The instruction. SMLAD adds to an int32 accumulator the two products of
// the low and high int16 halves of two registers,
//   acc + lo(a) lo(b) + hi(a) hi(b),
// with 32-bit wrap-around: on signed overflow it sets the sticky Q flag,
// which nothing reads, and does not saturate the result. Each product here
// is w (v - zp_in) with |w| <= 127 and |v - zp_in| <= 255, so |product| <=
// 32385, exact in the instruction's 32-bit product.
//
// Why the result is exact. The reference sums bias + the terms w (v - zp_in)
// in int32. The verifier proves |bias| + fan_in * 127 * 255 <= INT32_MAX
// before any kernel runs (model.cpp, check_int8_accumulator), so the
// reference's sum, and any partial sum in any order, is an int32
// (fast_i8.cpp's top comment). SMLAD's additions are modulo 2^32, so every
// accumulator here is the true partial sum modulo 2^32 whatever the order,
// and the final one, whose true value is an int32, is the reference's
// accumulator exactly. Every term is the reference's own: the offset is
// applied to each input, (v - zp_in) in [-255, 255] held as int16, not
// folded into the bias. Taps outside the image are 0 here and skipped by the
// reference, and the zeros that fill a last partial quad of taps (below)
// multiply zero weights: terms 0, the same sum. Requantisation is the
// reference's requantize(), once per output.
//
// Operand layout. A weight word is four consecutive int8 weights
// [w0 w1 w2 w3] (little-endian, loaded with memcpy: one LDR; unaligned LDR
// is allowed on these cores). SXTB16 sign-extends bytes 0 and 2 to the int16
// pair (w0, w2); SXTB16 with ROR #8 gives (w1, w3), as CMSIS-NN's
// read_and_pad_reordered. The inputs are held as int16 in the same
// interleaved order, each quad of taps (t0 t1 t2 t3) as (t0 t2 t1 t3), so two
// SMLADs give w0 t0 + w2 t2 + w1 t1 + w3 t3 without repacking the weights.
// When the tap count is not a multiple of 4, the last partial quad of a
// weight row is the word that ends at the row's end shifted right, so its
// 1 to 3 weights are the low bytes and the rest are 0 (no read outside the
// row), against input taps padded with 0.
//
// Convolution (stride 1, any padding): the output positions in pairs, in
// the order of the output plane. For each pair, the two input columns
// (im2col: the C x K x K taps of the position in the weights' order c, ky,
// kx, v - zp_in, 0 outside the image) go into a stack buffer of 2 x 512
// int16. Two horizontally adjacent positions whose kernel lies inside the
// image's width are built together, each input byte loaded once for both.
// Then, for each pair of output channels, one pass over the taps: per quad,
// two weight words, four column words, four SXTB16 and eight SMLADs
// (2 channels x 2 positions x 4 taps). An odd last channel takes a 1 x 2
// pass; an odd last position fills both columns and stores one result.
// Dense: the same code, as a 1 x 1 convolution of n_in channels on a 1 x 1
// input (one position; its column is built twice and half of the SMLADs are
// discarded; the dense layers are under 3 % of the network's MACs).
//
// Stack: about 2.3 KiB (the 2 KiB column buffer, 2,160 bytes of frame in
// convolve, and the callees' frames, -fstack-usage with gcc 12 -O2).
#include "reference.h"
#include "rbd/network.h"

#if defined(__ARM_FEATURE_DSP) && defined(__ARM_ARCH_PROFILE) && (__ARM_ARCH_PROFILE == 'M')
#define RBD_ARM_DSP_KERNELS 1  // NOLINT(cppcoreguidelines-macro-usage): a feature switch
#include <arm_acle.h>

#include <cstring>
#endif

namespace rbd {
namespace kernels {

#ifdef RBD_ARM_DSP_KERNELS

namespace {

constexpr std::uint32_t kMaxTaps = 512;  // taps per column (a multiple of 4): two columns of int16, 2 KiB

std::int32_t load_word(const void* p) noexcept {
  std::int32_t v = 0;
  std::memcpy(&v, p, sizeof v);  // one LDR
  return v;
}

// [w0 w1 w2 w3] -> (w0, w2) and (w1, w3), int16 pairs. The second is one
// SXTB16 with its rotate operand (ACLE has no rotate that GCC folds into it).
struct WeightPairs {
  std::int32_t even, odd;
};
WeightPairs widen(std::int32_t word) noexcept {
  std::int32_t odd = 0;
  asm("sxtb16 %0, %1, ror #8" : "=r"(odd) : "r"(word));
  return {__sxtb16(word), odd};
}

// The natural order of n int16 taps -> zeros up to a multiple of four, and
// each quad (t0 t1 t2 t3) as (t0 t2 t1 t3).
void interleave_quads(std::int16_t* d, std::uint32_t n) noexcept {
  for (std::uint32_t i = n; (i & 3u) != 0u; ++i) {
    d[i] = 0;
  }
  for (std::uint32_t i = 0; i < n; i += 4u) {
    const std::int16_t t1 = d[i + 1u];
    d[i + 1u] = d[i + 2u];
    d[i + 2u] = t1;
  }
}

// The two columns of a convolution's pair of positions: column 1 is
// kMaxTaps halfwords after column 0 (a constant load offset).
struct Columns {
  alignas(4) std::int16_t tap[2][kMaxTaps];
};

// The weight word of the last, partial quad of a row of `taps` weights
// (rest = taps % 4 in [1, 3]; taps >= 4): the word that ends at the row's
// end, shifted down so that its rest bytes are the low ones and the others
// are 0. w_end is the row's end. Its taps in the column are 0 past the row.
std::int32_t tail_word(const std::int8_t* w_end, std::uint32_t rest) noexcept {
  const auto word = static_cast<std::uint32_t>(load_word(w_end - 4));
  return static_cast<std::int32_t>(word >> (8u * (4u - rest)));
}

// Four taps of two channels (weight pairs x, y) at two positions (columns
// c and c + kMaxTaps).
struct Sums2x2 {
  std::int32_t s00, s01, s10, s11;
};
[[gnu::always_inline]] inline void mac_2x2(WeightPairs x, WeightPairs y, const std::int16_t* c, Sums2x2& s) noexcept {
  const std::int32_t a_even = load_word(c);
  const std::int32_t a_odd = load_word(c + 2);
  const std::int32_t b_even = load_word(c + kMaxTaps);
  const std::int32_t b_odd = load_word(c + kMaxTaps + 2u);
  s.s00 = __smlad(x.even, a_even, s.s00);
  s.s00 = __smlad(x.odd, a_odd, s.s00);
  s.s01 = __smlad(x.even, b_even, s.s01);
  s.s01 = __smlad(x.odd, b_odd, s.s01);
  s.s10 = __smlad(y.even, a_even, s.s10);
  s.s10 = __smlad(y.odd, a_odd, s.s10);
  s.s11 = __smlad(y.even, b_even, s.s11);
  s.s11 = __smlad(y.odd, b_odd, s.s11);
}

// Two output channels (weight rows w0, w0 + taps) x two positions: acc[r][k]
// += sum_t w_r[t] col_k[t]. Per quad: two weight words, four column words,
// four SXTB16, eight SMLAD.
[[gnu::noinline]] void dot_2x2(const std::int8_t* w0, std::uint32_t taps, const Columns& cols,
                               std::int32_t (&acc)[2][2]) noexcept {
  Sums2x2 s{acc[0][0], acc[0][1], acc[1][0], acc[1][1]};
  const std::int16_t* c = cols.tap[0];
  const std::int8_t* const end = w0 + (taps & ~3u);
  for (; w0 != end; w0 += 4, c += 4) {
    mac_2x2(widen(load_word(w0)), widen(load_word(w0 + taps)), c, s);
  }
  const std::uint32_t rest = taps & 3u;
  if (rest != 0u) {
    mac_2x2(widen(tail_word(w0 + rest, rest)), widen(tail_word(w0 + taps + rest, rest)), c, s);
  }
  acc[0][0] = s.s00;
  acc[0][1] = s.s01;
  acc[1][0] = s.s10;
  acc[1][1] = s.s11;
}

// Four taps of one channel at two positions.
[[gnu::always_inline]] inline void mac_1x2(WeightPairs x, const std::int16_t* c, std::int32_t (&s)[2]) noexcept {
  s[0] = __smlad(x.even, load_word(c), s[0]);
  s[0] = __smlad(x.odd, load_word(c + 2), s[0]);
  s[1] = __smlad(x.even, load_word(c + kMaxTaps), s[1]);
  s[1] = __smlad(x.odd, load_word(c + kMaxTaps + 2u), s[1]);
}

// One output channel x two positions (an odd last channel).
[[gnu::noinline]] void dot_1x2(const std::int8_t* w0, std::uint32_t taps, const Columns& cols,
                               std::int32_t (&acc)[2]) noexcept {
  std::int32_t s[2] = {acc[0], acc[1]};
  const std::int16_t* c = cols.tap[0];
  const std::int8_t* const end = w0 + (taps & ~3u);
  for (; w0 != end; w0 += 4, c += 4) {
    mac_1x2(widen(load_word(w0)), c, s);
  }
  const std::uint32_t rest = taps & 3u;
  if (rest != 0u) {
    mac_1x2(widen(tail_word(w0 + rest, rest)), c, s);
  }
  acc[0] = s[0];
  acc[1] = s[1];
}

// [lo, hi): the kernel offsets k for which o + k - padding lies in [0, n).
struct TapRange {
  std::uint32_t lo, hi;
};
TapRange valid_taps(std::uint32_t o, std::uint32_t n, std::uint32_t kernel, std::uint32_t padding) noexcept {
  const std::int64_t lo = o < padding ? std::int64_t{padding} - o : 0;
  std::int64_t hi = std::int64_t{n} + padding - o;
  hi = hi < kernel ? hi : std::int64_t{kernel};
  hi = hi < lo ? lo : hi;
  return {static_cast<std::uint32_t>(lo), static_cast<std::uint32_t>(hi)};
}

// The im2col column of output position (y, x): the taps (c, ky, kx) of the
// weights' order, v - zp_in, 0 outside the image; then interleaved.
[[gnu::noinline]] void build_column(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in,
                                    std::uint32_t y, std::uint32_t x, std::int16_t* col) noexcept {
  const std::uint32_t K = g.kernel;
  const TapRange rows = valid_taps(y, g.in_height, K, g.padding);
  const TapRange cols = valid_taps(x, g.in_width, K, g.padding);
  const std::uint32_t n = g.in_channels * K * K;
  if (g.padding != 0u) {
    for (std::uint32_t i = 0; i < n; ++i) {
      col[i] = 0;
    }
  }
  const std::uint32_t span = cols.hi - cols.lo;
  // Input (c, y + ky - padding, x + cols.lo - padding) is at c * in_h * in_w
  // + ky * in_w + first; the padding terms cancel for every tap inside.
  const std::size_t first = static_cast<std::size_t>(y + rows.lo - g.padding) * g.in_width + (x + cols.lo - g.padding);
  const std::size_t plane = static_cast<std::size_t>(g.in_height) * g.in_width;
  for (std::uint32_t c = 0; c < g.in_channels && rows.lo < rows.hi && span != 0u; ++c) {
    const std::int8_t* src = in + c * plane + first;  // only formed when a tap is inside
    std::int16_t* d = col + (c * K + rows.lo) * K + cols.lo;
    for (std::uint32_t ky = rows.lo; ky < rows.hi; ++ky, src += g.in_width, d += K) {
      for (std::uint32_t i = 0; i < span; ++i) {
        d[i] = static_cast<std::int16_t>(src[i] - zp_in);  // in [-255, 255]
      }
    }
  }
  interleave_quads(col, n);
}

// Both columns of the adjacent positions (y, x) and (y, x + 1) when the
// kernel lies inside the image horizontally for both (padding <= x and
// x + 1 + kernel - 1 - padding < in_width): each input byte is loaded and
// offset once, for the two columns it belongs to. Rows outside the image
// are 0.
[[gnu::noinline]] void build_column_pair(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in,
                                         std::uint32_t y, std::uint32_t x, Columns& cols) noexcept {
  const std::uint32_t K = g.kernel;
  const std::uint32_t n = g.in_channels * K * K;
  const TapRange rows = valid_taps(y, g.in_height, K, g.padding);
  if (rows.hi - rows.lo != K) {
    for (std::uint32_t i = 0; i < n; ++i) {
      cols.tap[0][i] = 0;
      cols.tap[1][i] = 0;
    }
  }
  const std::size_t plane = static_cast<std::size_t>(g.in_height) * g.in_width;
  const std::size_t first = static_cast<std::size_t>(y + rows.lo - g.padding) * g.in_width + (x - g.padding);
  for (std::uint32_t c = 0; c < g.in_channels && rows.lo < rows.hi; ++c) {
    const std::int8_t* src = in + c * plane + first;
    std::int16_t* d = cols.tap[0] + (c * K + rows.lo) * K;
    for (std::uint32_t ky = rows.lo; ky < rows.hi; ++ky, src += g.in_width, d += K) {
      auto v = static_cast<std::int16_t>(src[0] - zp_in);
      for (std::uint32_t kx = 0; kx < K; ++kx) {  // src[K] is column x + K - padding < in_width
        const auto next = static_cast<std::int16_t>(src[kx + 1u] - zp_in);
        d[kx] = v;
        d[kx + kMaxTaps] = next;
        v = next;
      }
    }
  }
  interleave_quads(cols.tap[0], n);
  interleave_quads(cols.tap[1], n);
}

struct Requant {
  const std::int32_t* b;
  const std::int32_t* multiplier;
  const std::uint8_t* shift;
  std::int32_t zp_out;
};

// The reference's requantisation of output channel o (not inlined: the
// 64-bit arithmetic in one place, called once per output).
[[gnu::noinline]] std::int8_t requantize_channel(const Requant& rq, std::uint32_t o, std::int32_t acc) noexcept {
  return requantize(acc, rq.multiplier[o], rq.shift[o], rq.zp_out);
}
// dst[0] and, if two, dst[1]: acc[0] and acc[1] requantised for channel o.
void store(const Requant& rq, std::uint32_t o, const std::int32_t (&acc)[2], bool two, std::int8_t* dst) noexcept {
  dst[0] = requantize_channel(rq, o, acc[0]);
  if (two) {
    dst[1] = requantize_channel(rq, o, acc[1]);
  }
}

// All output channels of the two positions in cols (with one position, both
// columns hold it and only the first result is stored). out points at the
// first position in channel 0; channels are plane apart.
void output_columns(const Columns& cols, bool two, std::uint32_t taps, std::uint32_t channels, const std::int8_t* w,
                    const Requant& rq, std::int8_t* out, std::uint32_t plane) noexcept {
  std::uint32_t o = 0;
  for (; o + 2u <= channels; o += 2u) {
    std::int32_t acc[2][2] = {{rq.b[o], rq.b[o]}, {rq.b[o + 1u], rq.b[o + 1u]}};
    dot_2x2(w + static_cast<std::size_t>(o) * taps, taps, cols, acc);
    store(rq, o, acc[0], two, out + static_cast<std::size_t>(o) * plane);
    store(rq, o + 1u, acc[1], two, out + static_cast<std::size_t>(o + 1u) * plane);
  }
  if (o < channels) {
    std::int32_t acc[2] = {rq.b[o], rq.b[o]};
    dot_1x2(w + static_cast<std::size_t>(o) * taps, taps, cols, acc);
    store(rq, o, acc, two, out + static_cast<std::size_t>(o) * plane);
  }
}

// (y, x) -> the next position of the output plane.
void step(std::uint32_t& x, std::uint32_t& y, std::uint32_t width) noexcept {
  if (++x == width) {
    x = 0;
    ++y;
  }
}

// The whole layer, stride 1, taps <= kMaxTaps; a dense layer is the 1 x 1
// case (one position).
void convolve(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in, const std::int8_t* w,
              const Requant& rq, std::int8_t* out) noexcept {
  Columns cols;  // 2 KiB
  const std::uint32_t taps = g.in_channels * g.kernel * g.kernel;
  const std::uint32_t plane = g.out_height * g.out_width;
  std::uint32_t y = 0;
  std::uint32_t x = 0;
  for (std::uint32_t p = 0; p < plane; p += 2u) {
    const bool two = p + 1u < plane;
    if (two && x + 1u < g.out_width && x >= g.padding && x + g.kernel - g.padding < g.in_width) {
      build_column_pair(g, in, zp_in, y, x, cols);
      step(x, y, g.out_width);
      step(x, y, g.out_width);
    } else {
      for (std::uint32_t k = 0; k < 2u; ++k) {  // an odd last position fills both columns
        build_column(g, in, zp_in, y, x, cols.tap[k]);
        if (k == 0u || two) {
          step(x, y, g.out_width);
        }
      }
    }
    output_columns(cols, two, taps, g.out_channels, w, rq, out + p, plane);
  }
}

}  // namespace

bool conv2d_i8_dsp(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in, const std::int8_t* w,
                   const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift,
                   std::int32_t zp_out, std::int8_t* out) noexcept {
  // taps: the fan-in, which the verifier bounds (no overflow).
  const std::uint32_t taps = g.in_channels * g.kernel * g.kernel;
  if (kernel_choice() == KernelChoice::kPortable || g.stride != 1u || taps < 4u || taps > kMaxTaps) {
    return false;
  }
  convolve(g, in, zp_in, w, Requant{b, multiplier, shift, zp_out}, out);
  return true;
}

bool dense_i8_dsp(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                  const std::int8_t* w, const std::int32_t* b, const std::int32_t* multiplier,
                  const std::uint8_t* shift, std::int32_t zp_out, std::int8_t* out) noexcept {
  if (kernel_choice() == KernelChoice::kPortable || n_in < 4u || n_in > kMaxTaps) {
    return false;
  }
  // The same sums as a 1 x 1 convolution of n_in channels on a 1 x 1 image.
  const Conv2dGeometry g{n_in, 1u, 1u, n_out, 1u, 1u, 1u, 1u, 0u};
  convolve(g, in, zp_in, w, Requant{b, multiplier, shift, zp_out}, out);
  return true;
}

#else  // not an M-profile core with the DSP extension

bool conv2d_i8_dsp(const Conv2dGeometry& /*g*/, const std::int8_t* /*in*/, std::int32_t /*zp_in*/,
                   const std::int8_t* /*w*/, const std::int32_t* /*b*/, const std::int32_t* /*multiplier*/,
                   const std::uint8_t* /*shift*/, std::int32_t /*zp_out*/, std::int8_t* /*out*/) noexcept {
  return false;
}
bool dense_i8_dsp(std::uint32_t /*n_in*/, std::uint32_t /*n_out*/, const std::int8_t* /*in*/, std::int32_t /*zp_in*/,
                  const std::int8_t* /*w*/, const std::int32_t* /*b*/, const std::int32_t* /*multiplier*/,
                  const std::uint8_t* /*shift*/, std::int32_t /*zp_out*/, std::int8_t* /*out*/) noexcept {
  return false;
}

#endif

}  // namespace kernels
}  // namespace rbd
