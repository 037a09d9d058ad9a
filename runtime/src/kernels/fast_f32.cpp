// Fast float32 convolution, bit-identical to the reference conv2d_f32.
//
// Why this is exact: each output is still b + w_1 x_1 + w_2 x_2 + ... summed
// in the reference's order (c, then ky, then kx), one rounding per product
// and per addition (no contraction: -ffp-contract=off), and the taps the
// reference skips at the padded border are skipped here too (adding w * 0
// instead could turn an accumulated -0 into +0). Only the order in which
// different outputs are computed changes: the loops over (c, ky, kx) are
// outside, and one contiguous loop over a block of outputs, which the
// compiler vectorises, is inside. The block layout is that of fast_i8.cpp.
#include "reference.h"

namespace rbd {
namespace kernels {
namespace {

constexpr std::uint32_t kAccWords = 512;  // float accumulators on the stack: 2 KiB
constexpr std::uint32_t kGroup = 4;
constexpr std::uint32_t kGroupWords = kAccWords / kGroup;
using GroupAccumulators = float[kGroup][kGroupWords];

// acc_j[i] += w_j * src[i] for the four channels j, i < n.
void multiply_add4(GroupAccumulators& acc, const float* src, std::uint32_t n, const float* w) noexcept {
  float* a0 = acc[0];
  float* a1 = acc[1];
  float* a2 = acc[2];
  float* a3 = acc[3];
  const float w0 = w[0];
  const float w1 = w[1];
  const float w2 = w[2];
  const float w3 = w[3];
  for (std::uint32_t i = 0; i < n; ++i) {
    const float v = src[i];
    a0[i] += w0 * v;
    a1[i] += w1 * v;
    a2[i] += w2 * v;
    a3[i] += w3 * v;
  }
}

void multiply_add(float* acc, const float* src, std::uint32_t n, float w) noexcept {
  for (std::uint32_t i = 0; i < n; ++i) {
    acc[i] += w * src[i];
  }
}

// Padding 0, stride 1: output channels o .. o + group - 1, output rows y0 ..
// y0 + rows - 1, accumulators with the input's row stride.
void unpadded_block(const Conv2dGeometry& g, std::uint32_t o, std::uint32_t group, std::uint32_t y0,
                    std::uint32_t rows, const float* in, const float* w, const float* b,
                    GroupAccumulators& acc) noexcept {
  const std::uint32_t K = g.kernel;
  const std::size_t weights_per_channel = static_cast<std::size_t>(g.in_channels) * K * K;
  const std::uint32_t n = (rows - 1u) * g.in_width + g.out_width;  // no read past the input plane
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    const float bias = j < group ? b[o + j] : 0.0f;
    for (std::uint32_t i = 0; i < n; ++i) {
      acc[j][i] = bias;
    }
  }
  for (std::uint32_t c = 0; c < g.in_channels; ++c) {
    const float* plane = in + static_cast<std::size_t>(c) * g.in_height * g.in_width;
    for (std::uint32_t ky = 0; ky < K; ++ky) {
      for (std::uint32_t kx = 0; kx < K; ++kx) {
        const std::size_t k = (static_cast<std::size_t>(c) * K + ky) * K + kx;
        float wv[kGroup] = {0.0f, 0.0f, 0.0f, 0.0f};
        for (std::uint32_t j = 0; j < group; ++j) {
          wv[j] = w[(o + j) * weights_per_channel + k];
        }
        multiply_add4(acc, plane + static_cast<std::size_t>(y0 + ky) * g.in_width + kx, n, wv);
      }
    }
  }
}

void conv_unpadded(const Conv2dGeometry& g, const float* in, const float* w, const float* b, float* out) noexcept {
  const std::uint32_t rows_per_block = kGroupWords / g.in_width;
  GroupAccumulators acc = {};
  for (std::uint32_t o = 0; o < g.out_channels; o += kGroup) {
    const std::uint32_t left = g.out_channels - o;  // >= 1
    const std::uint32_t group = left < kGroup ? left : kGroup;
    for (std::uint32_t y0 = 0; y0 < g.out_height; y0 += rows_per_block) {
      const std::uint32_t rows = (g.out_height - y0) < rows_per_block ? (g.out_height - y0) : rows_per_block;
      unpadded_block(g, o, group, y0, rows, in, w, b, acc);
      // group is in [1, 4] (o < out_channels); cppcheck 2.10 loses that.
      // cppcheck-suppress knownConditionTrueFalse
      for (std::uint32_t j = 0; j < group; ++j) {
        for (std::uint32_t r = 0; r < rows; ++r) {
          const float* row = acc[j] + static_cast<std::size_t>(r) * g.in_width;
          float* dst = out + (static_cast<std::size_t>(o + j) * g.out_height + y0 + r) * g.out_width;
          for (std::uint32_t x = 0; x < g.out_width; ++x) {
            dst[x] = row[x];
          }
        }
      }
    }
  }
}

// Any padding, stride 1: one output channel, rows of the output's width,
// the columns whose input is inside the image.
// NOLINTNEXTLINE(readability-function-cognitive-complexity)
void conv_padded(const Conv2dGeometry& g, const float* in, const float* w, const float* b, float* out) noexcept {
  const std::uint32_t K = g.kernel;
  const std::uint32_t P = g.padding;
  const std::uint32_t rows_per_block = kAccWords / g.out_width;
  float acc[kAccWords] = {};
  for (std::uint32_t o = 0; o < g.out_channels; ++o) {
    const float* w_o = w + static_cast<std::size_t>(o) * g.in_channels * K * K;
    for (std::uint32_t y0 = 0; y0 < g.out_height; y0 += rows_per_block) {
      const std::uint32_t rows = (g.out_height - y0) < rows_per_block ? (g.out_height - y0) : rows_per_block;
      for (std::uint32_t i = 0; i < rows * g.out_width; ++i) {
        acc[i] = b[o];
      }
      for (std::uint32_t c = 0; c < g.in_channels; ++c) {
        const float* plane = in + static_cast<std::size_t>(c) * g.in_height * g.in_width;
        for (std::uint32_t ky = 0; ky < K; ++ky) {
          for (std::uint32_t kx = 0; kx < K; ++kx) {
            const float wv = w_o[(c * K + ky) * K + kx];
            const ColumnRange cols = valid_columns(g, kx);
            if (cols.lo >= cols.hi) {
              continue;
            }
            const std::uint32_t x_lo = cols.lo;
            const std::uint32_t x_hi = cols.hi;
            for (std::uint32_t r = 0; r < rows; ++r) {
              const std::uint32_t y = y0 + r + ky;  // input row + P
              if (y < P || y - P >= g.in_height) {
                continue;  // outside the image: the reference skips the tap
              }
              multiply_add(acc + static_cast<std::size_t>(r) * g.out_width + x_lo,
                           plane + static_cast<std::size_t>(y - P) * g.in_width + (x_lo + kx - P), x_hi - x_lo, wv);
            }
          }
        }
      }
      float* dst = out + (static_cast<std::size_t>(o) * g.out_height + y0) * g.out_width;
      for (std::uint32_t i = 0; i < rows * g.out_width; ++i) {
        dst[i] = acc[i];
      }
    }
  }
}

}  // namespace

void conv2d_f32_fast(const Conv2dGeometry& g, const float* in, const float* w, const float* b, float* out) noexcept {
  if (conv2d_f32_x86(g, in, w, b, out) || conv2d_f32_neon(g, in, w, b, out)) {
    return;
  }
  if (g.stride == 1u && g.padding == 0u && g.in_width <= kGroupWords) {
    conv_unpadded(g, in, w, b, out);
  } else if (g.stride == 1u && g.out_width <= kAccWords) {
    conv_padded(g, in, w, b, out);
  } else {
    conv2d_f32(g, in, w, b, out);
  }
}

void dense_f32_fast(std::uint32_t n_in, std::uint32_t n_out, const float* in, const float* w, const float* b,
                    float* out) noexcept {
  if (dense_f32_x86(n_in, n_out, in, w, b, out) || dense_f32_neon(n_in, n_out, in, w, b, out)) {
    return;
  }
  dense_f32(n_in, n_out, in, w, b, out);
}

void activation_f32_fast(schema::ActivationKind kind, float alpha, std::uint32_t n, float* x) noexcept {
  if (kind == schema::ActivationKind::Elu && (elu_f32_x86(alpha, n, x) || elu_f32_neon(alpha, n, x))) {
    return;
  }
  activation_f32(kind, alpha, n, x);
}

}  // namespace kernels
}  // namespace rbd
