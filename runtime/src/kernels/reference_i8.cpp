#include "reference.h"

namespace rbd {
namespace kernels {

// The reference convolution stays one plain loop nest in a fixed summation
// order: it is the oracle for any optimised kernel (docs/runtime.md).
// NOLINTNEXTLINE(readability-function-cognitive-complexity)
void conv2d_i8(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in, const std::int8_t* w,
               const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift, std::int32_t zp_out,
               std::int8_t* out) noexcept {
  const std::int32_t pad = static_cast<std::int32_t>(g.padding);
  const std::int32_t in_h = static_cast<std::int32_t>(g.in_height);
  const std::int32_t in_w = static_cast<std::int32_t>(g.in_width);
  for (std::uint32_t o = 0; o < g.out_channels; ++o) {
    for (std::uint32_t y = 0; y < g.out_height; ++y) {
      for (std::uint32_t x = 0; x < g.out_width; ++x) {
        std::int32_t acc = b[o];
        for (std::uint32_t c = 0; c < g.in_channels; ++c) {
          for (std::uint32_t ky = 0; ky < g.kernel; ++ky) {
            const std::int32_t iy = static_cast<std::int32_t>(y * g.stride + ky) - pad;
            if (iy < 0 || iy >= in_h) {
              continue;  // zero padding: real 0 is (zp_in - zp_in) = 0
            }
            for (std::uint32_t kx = 0; kx < g.kernel; ++kx) {
              const std::int32_t ix = static_cast<std::int32_t>(x * g.stride + kx) - pad;
              if (ix < 0 || ix >= in_w) {
                continue;
              }
              const std::int32_t v = in[(c * g.in_height + static_cast<std::uint32_t>(iy)) * g.in_width +
                                        static_cast<std::uint32_t>(ix)];
              acc += static_cast<std::int32_t>(w[((o * g.in_channels + c) * g.kernel + ky) * g.kernel + kx]) *
                     (v - zp_in);
            }
          }
        }
        out[(o * g.out_height + y) * g.out_width + x] = requantize(acc, multiplier[o], shift[o], zp_out);
      }
    }
  }
}

void dense_i8(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in, const std::int8_t* w,
              const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift, std::int32_t zp_out,
              std::int8_t* out) noexcept {
  for (std::uint32_t o = 0; o < n_out; ++o) {
    std::int32_t acc = b[o];
    const std::int8_t* row = w + static_cast<std::size_t>(o) * n_in;
    for (std::uint32_t i = 0; i < n_in; ++i) {
      acc += static_cast<std::int32_t>(row[i]) * (static_cast<std::int32_t>(in[i]) - zp_in);
    }
    out[o] = requantize(acc, multiplier[o], shift[o], zp_out);
  }
}

void dense_i8_to_f32(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                     const std::int8_t* w, const std::int32_t* b, const float* scale, float* out) noexcept {
  for (std::uint32_t o = 0; o < n_out; ++o) {
    std::int32_t acc = b[o];
    const std::int8_t* row = w + static_cast<std::size_t>(o) * n_in;
    for (std::uint32_t i = 0; i < n_in; ++i) {
      acc += static_cast<std::int32_t>(row[i]) * (static_cast<std::int32_t>(in[i]) - zp_in);
    }
    out[o] = static_cast<float>(acc) * scale[o];
  }
}

void channel_affine_i8(std::uint32_t channels, std::uint32_t plane, std::int32_t zp_in, const std::int8_t* w,
                       const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift,
                       std::int32_t zp_out, std::int8_t* x) noexcept {
  for (std::uint32_t c = 0; c < channels; ++c) {
    for (std::uint32_t p = 0; p < plane; ++p) {
      const std::size_t i = static_cast<std::size_t>(c) * plane + p;
      const std::int32_t acc = b[c] + static_cast<std::int32_t>(w[c]) * (static_cast<std::int32_t>(x[i]) - zp_in);
      x[i] = requantize(acc, multiplier[c], shift[c], zp_out);
    }
  }
}

void lookup_i8(std::uint32_t n, const std::int8_t* table, std::int8_t* x) noexcept {
  for (std::uint32_t i = 0; i < n; ++i) {
    x[i] = table[static_cast<std::int32_t>(x[i]) + 128];
  }
}

}  // namespace kernels
}  // namespace rbd
