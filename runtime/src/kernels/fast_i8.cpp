// Fast int8 convolution, bit-identical to the reference conv2d_i8.
//
// Why reordering is exact: every term w * (v - zp_in) and every partial sum
// is an integer that int32 holds, so the sum does not depend on its order.
// The model verifier proves the bound from the weights before any kernel
// runs (model.cpp, check_int8_accumulator): weights lie in [-127, 127],
// |v - zp_in| <= 255, and |bias| + fan_in * 127 * 255 <= INT32_MAX. Any partial
// sum in any order is the bias plus some of the terms, so it is bounded by
// the same figure. Each product also fits int16 (|w (v - zp)| <= 32385), which
// lets the compiler use 16-bit multiplies.
//
// Loop order: for each output channel and block of output rows, the int32
// accumulators of the block live in a small stack array. For every weight
// (c, ky, kx), one contiguous loop adds w * (input - zp_in) to all
// accumulators of the block, and the compiler vectorises it. Without
// padding, a block's accumulators are laid out with the input's row stride,
// so that loop runs over the whole block at once (the in_w - out_w unused
// columns are computed and ignored). With padding it runs row by row over
// the columns whose input is inside the image. Strides other than 1 use the
// reference loop.
#include "reference.h"

namespace rbd {
namespace kernels {
namespace {

// Accumulators of one block on the stack: 2 KiB (the unpadded path splits
// them among four output channels).
constexpr std::uint32_t kAccWords = 512;

void requantize_row(const std::int32_t* acc, std::uint32_t n, std::int32_t multiplier, std::uint32_t shift,
                    std::int32_t zp_out, std::int8_t* out) noexcept {
  for (std::uint32_t x = 0; x < n; ++x) {
    out[x] = requantize(acc[x], multiplier, shift, zp_out);
  }
}

// acc[i] += w * (src[i] - zp) for i < n.
void multiply_add(std::int32_t* acc, const std::int8_t* src, std::uint32_t n, std::int16_t w,
                  std::int16_t zp) noexcept {
  for (std::uint32_t i = 0; i < n; ++i) {
    const auto d = static_cast<std::int16_t>(static_cast<std::int16_t>(src[i]) - zp);  // in [-255, 255]
    acc[i] += static_cast<std::int16_t>(w * d);                                        // |w d| <= 32385
  }
}

// The same for four output channels that read the same input: each input
// value is loaded and offset once for all four.
constexpr std::uint32_t kGroup = 4;
constexpr std::uint32_t kGroupWords = kAccWords / kGroup;
using GroupAccumulators = std::int32_t[kGroup][kGroupWords];

void multiply_add4(GroupAccumulators& acc, const std::int8_t* src, std::uint32_t n, const std::int16_t* w,
                   std::int16_t zp) noexcept {
  std::int32_t* a0 = acc[0];
  std::int32_t* a1 = acc[1];
  std::int32_t* a2 = acc[2];
  std::int32_t* a3 = acc[3];
  const std::int16_t w0 = w[0];
  const std::int16_t w1 = w[1];
  const std::int16_t w2 = w[2];
  const std::int16_t w3 = w[3];
  for (std::uint32_t i = 0; i < n; ++i) {
    const auto d = static_cast<std::int16_t>(static_cast<std::int16_t>(src[i]) - zp);
    a0[i] += static_cast<std::int16_t>(w0 * d);
    a1[i] += static_cast<std::int16_t>(w1 * d);
    a2[i] += static_cast<std::int16_t>(w2 * d);
    a3[i] += static_cast<std::int16_t>(w3 * d);
  }
}

// One block of the unpadded path: output channels o .. o + group - 1 (group
// in [1, 4]; the missing ones get zero weights and are not stored), output
// rows y0 .. y0 + rows - 1.
struct Block {
  std::uint32_t o, group, y0, rows;
};

void unpadded_block(const Conv2dGeometry& g, const Block& blk, const std::int8_t* in, std::int16_t zp_in,
                    const std::int8_t* w, const std::int32_t* b, GroupAccumulators& acc) noexcept {
  const std::uint32_t K = g.kernel;
  const std::size_t weights_per_channel = static_cast<std::size_t>(g.in_channels) * K * K;
  // The last row needs out_width columns only: no read past the input plane.
  const std::uint32_t n = (blk.rows - 1u) * g.in_width + g.out_width;
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    const std::int32_t bias = j < blk.group ? b[blk.o + j] : 0;
    for (std::uint32_t i = 0; i < n; ++i) {
      acc[j][i] = bias;
    }
  }
  for (std::uint32_t c = 0; c < g.in_channels; ++c) {
    const std::int8_t* plane = in + static_cast<std::size_t>(c) * g.in_height * g.in_width;
    for (std::uint32_t ky = 0; ky < K; ++ky) {
      for (std::uint32_t kx = 0; kx < K; ++kx) {
        const std::size_t k = (static_cast<std::size_t>(c) * K + ky) * K + kx;
        std::int16_t wv[kGroup] = {0, 0, 0, 0};
        for (std::uint32_t j = 0; j < blk.group; ++j) {
          wv[j] = w[(blk.o + j) * weights_per_channel + k];
        }
        multiply_add4(acc, plane + static_cast<std::size_t>(blk.y0 + ky) * g.in_width + kx, n, wv, zp_in);
      }
    }
  }
}

// Padding 0: accumulators with the input's row stride, for groups of four
// output channels.
void conv_unpadded(const Conv2dGeometry& g, const std::int8_t* in, std::int16_t zp_in, const std::int8_t* w,
                   const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift,
                   std::int32_t zp_out, std::int8_t* out) noexcept {
  const std::uint32_t rows_per_block = kGroupWords / g.in_width;
  GroupAccumulators acc = {};
  for (std::uint32_t o = 0; o < g.out_channels; o += kGroup) {
    const std::uint32_t left = g.out_channels - o;  // >= 1
    const std::uint32_t group = left < kGroup ? left : kGroup;
    for (std::uint32_t y0 = 0; y0 < g.out_height; y0 += rows_per_block) {
      const std::uint32_t rows = (g.out_height - y0) < rows_per_block ? (g.out_height - y0) : rows_per_block;
      unpadded_block(g, Block{o, group, y0, rows}, in, zp_in, w, b, acc);
      for (std::uint32_t j = 0; j < group; ++j) {
        for (std::uint32_t r = 0; r < rows; ++r) {
          requantize_row(acc[j] + static_cast<std::size_t>(r) * g.in_width, g.out_width, multiplier[o + j],
                         shift[o + j], zp_out, out + (static_cast<std::size_t>(o + j) * g.out_height + y0 + r) * g.out_width);
        }
      }
    }
  }
}

// Any padding: accumulators with the output's row stride, clipped columns.
// NOLINTNEXTLINE(readability-function-cognitive-complexity)
void conv_padded(const Conv2dGeometry& g, const std::int8_t* in, std::int16_t zp_in, const std::int8_t* w,
                 const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift,
                 std::int32_t zp_out, std::int8_t* out) noexcept {
  const std::uint32_t K = g.kernel;
  const std::uint32_t P = g.padding;
  const std::uint32_t rows_per_block = kAccWords / g.out_width;
  std::int32_t acc[kAccWords] = {};
  for (std::uint32_t o = 0; o < g.out_channels; ++o) {
    const std::int8_t* w_o = w + static_cast<std::size_t>(o) * g.in_channels * K * K;
    for (std::uint32_t y0 = 0; y0 < g.out_height; y0 += rows_per_block) {
      const std::uint32_t rows = (g.out_height - y0) < rows_per_block ? (g.out_height - y0) : rows_per_block;
      for (std::uint32_t i = 0; i < rows * g.out_width; ++i) {
        acc[i] = b[o];
      }
      for (std::uint32_t c = 0; c < g.in_channels; ++c) {
        const std::int8_t* plane = in + static_cast<std::size_t>(c) * g.in_height * g.in_width;
        for (std::uint32_t ky = 0; ky < K; ++ky) {
          for (std::uint32_t kx = 0; kx < K; ++kx) {
            const std::int8_t wv = w_o[(c * K + ky) * K + kx];
            if (wv == 0) {
              continue;
            }
            const ColumnRange cols = valid_columns(g, kx);
            if (cols.lo >= cols.hi) {
              continue;
            }
            const std::uint32_t x_lo = cols.lo;
            const std::uint32_t x_hi = cols.hi;
            for (std::uint32_t r = 0; r < rows; ++r) {
              const std::uint32_t y = y0 + r + ky;  // input row + P
              if (y < P || y - P >= g.in_height) {
                continue;  // zero padding: real 0 adds nothing
              }
              multiply_add(acc + static_cast<std::size_t>(r) * g.out_width + x_lo,
                           plane + static_cast<std::size_t>(y - P) * g.in_width + (x_lo + kx - P), x_hi - x_lo, wv,
                           zp_in);
            }
          }
        }
      }
      for (std::uint32_t r = 0; r < rows; ++r) {
        requantize_row(acc + static_cast<std::size_t>(r) * g.out_width, g.out_width, multiplier[o], shift[o], zp_out,
                       out + (static_cast<std::size_t>(o) * g.out_height + y0 + r) * g.out_width);
      }
    }
  }
}

}  // namespace

void conv2d_i8_fast(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in, const std::int8_t* w,
                    const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift,
                    std::int32_t zp_out, std::int8_t* out) noexcept {
  if (conv2d_i8_avx512(g, in, zp_in, w, b, multiplier, shift, zp_out, out) ||
      conv2d_i8_avx2(g, in, zp_in, w, b, multiplier, shift, zp_out, out) ||
      conv2d_i8_neon(g, in, zp_in, w, b, multiplier, shift, zp_out, out) ||
      conv2d_i8_dsp(g, in, zp_in, w, b, multiplier, shift, zp_out, out)) {
    return;
  }
  conv2d_i8_portable(g, in, zp_in, w, b, multiplier, shift, zp_out, out);
}

void dense_i8_fast(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                   const std::int8_t* w, const std::int32_t* b, const std::int32_t* multiplier,
                   const std::uint8_t* shift, std::int32_t zp_out, std::int8_t* out) noexcept {
  if (dense_i8_avx512(n_in, n_out, in, zp_in, w, b, multiplier, shift, zp_out, out) ||
      dense_i8_avx2(n_in, n_out, in, zp_in, w, b, multiplier, shift, zp_out, out) ||
      dense_i8_neon(n_in, n_out, in, zp_in, w, b, multiplier, shift, zp_out, out) ||
      dense_i8_dsp(n_in, n_out, in, zp_in, w, b, multiplier, shift, zp_out, out)) {
    return;
  }
  dense_i8(n_in, n_out, in, zp_in, w, b, multiplier, shift, zp_out, out);
}

void dense_i8_to_f32_fast(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                          const std::int8_t* w, const std::int32_t* b, const float* scale, float* out) noexcept {
  if (!dense_i8_to_f32_avx512(n_in, n_out, in, zp_in, w, b, scale, out)) {
    dense_i8_to_f32(n_in, n_out, in, zp_in, w, b, scale, out);
  }
}

void lookup_i8_fast(std::uint32_t n, const std::int8_t* table, std::int8_t* x) noexcept {
  if (!lookup_i8_avx512(n, table, x) && !lookup_i8_avx2(n, table, x)) {
    lookup_i8(n, table, x);
  }
}

void conv2d_i8_portable(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in, const std::int8_t* w,
                        const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift,
                        std::int32_t zp_out, std::int8_t* out) noexcept {
  const std::int16_t zp = static_cast<std::int16_t>(zp_in);  // an int8 zero point
  if (g.stride == 1u && g.padding == 0u && g.in_width <= kGroupWords) {
    conv_unpadded(g, in, zp, w, b, multiplier, shift, zp_out, out);
  } else if (g.stride == 1u && g.out_width <= kAccWords) {
    conv_padded(g, in, zp, w, b, multiplier, shift, zp_out, out);
  } else {
    conv2d_i8(g, in, zp_in, w, b, multiplier, shift, zp_out, out);
  }
}

}  // namespace kernels
}  // namespace rbd
