#include "rbd/detmath.h"
#include "reference.h"

namespace rbd {
namespace kernels {

// The reference convolution stays one plain loop nest in a fixed summation
// order: it is the oracle for any optimised kernel (docs/runtime.md).
// NOLINTNEXTLINE(readability-function-cognitive-complexity)
void conv2d_f32(const Conv2dGeometry& g, const float* in, const float* w, const float* b, float* out) noexcept {
  const std::int32_t pad = static_cast<std::int32_t>(g.padding);
  const std::int32_t in_h = static_cast<std::int32_t>(g.in_height);
  const std::int32_t in_w = static_cast<std::int32_t>(g.in_width);
  for (std::uint32_t o = 0; o < g.out_channels; ++o) {
    for (std::uint32_t y = 0; y < g.out_height; ++y) {
      for (std::uint32_t x = 0; x < g.out_width; ++x) {
        float acc = b[o];
        for (std::uint32_t c = 0; c < g.in_channels; ++c) {
          for (std::uint32_t ky = 0; ky < g.kernel; ++ky) {
            const std::int32_t iy = static_cast<std::int32_t>(y * g.stride + ky) - pad;
            if (iy < 0 || iy >= in_h) {
              continue;
            }
            for (std::uint32_t kx = 0; kx < g.kernel; ++kx) {
              const std::int32_t ix = static_cast<std::int32_t>(x * g.stride + kx) - pad;
              if (ix < 0 || ix >= in_w) {
                continue;
              }
              const float v = in[(c * g.in_height + static_cast<std::uint32_t>(iy)) * g.in_width +
                                 static_cast<std::uint32_t>(ix)];
              acc += w[((o * g.in_channels + c) * g.kernel + ky) * g.kernel + kx] * v;
            }
          }
        }
        out[(o * g.out_height + y) * g.out_width + x] = acc;
      }
    }
  }
}

void dense_f32(std::uint32_t n_in, std::uint32_t n_out, const float* in, const float* w, const float* b,
               float* out) noexcept {
  for (std::uint32_t o = 0; o < n_out; ++o) {
    float acc = b[o];
    const float* row = w + static_cast<std::size_t>(o) * n_in;
    for (std::uint32_t i = 0; i < n_in; ++i) {
      acc += row[i] * in[i];
    }
    out[o] = acc;
  }
}

void activation_f32(schema::ActivationKind kind, float alpha, std::uint32_t n, float* x) noexcept {
  switch (kind) {
    case schema::ActivationKind::Identity:
      return;
    case schema::ActivationKind::Elu:
      for (std::uint32_t i = 0; i < n; ++i) {
        // detmath has no expm1, and this expression defines the golden ELU bits.
        // cppcheck-suppress unpreciseMathCall
        x[i] = x[i] > 0.0f ? x[i] : alpha * (detmath::exp(x[i]) - 1.0f);
      }
      return;
    case schema::ActivationKind::Relu:
      for (std::uint32_t i = 0; i < n; ++i) {
        x[i] = x[i] > 0.0f ? x[i] : 0.0f;
      }
      return;
    case schema::ActivationKind::Sigmoid:
      for (std::uint32_t i = 0; i < n; ++i) {
        x[i] = 1.0f / (1.0f + detmath::exp(-x[i]));
      }
      return;
  }
}

void channel_affine_f32(std::uint32_t channels, std::uint32_t plane, const float* scale, const float* offset,
                        float* x) noexcept {
  for (std::uint32_t c = 0; c < channels; ++c) {
    for (std::uint32_t p = 0; p < plane; ++p) {
      x[c * plane + p] = x[c * plane + p] * scale[c] + offset[c];
    }
  }
}

}  // namespace kernels
}  // namespace rbd
