// Reference kernels: the plainest correct loops, kept as the oracle that
// every optimised kernel must match bit for bit. Tensors are CHW; shapes
// are checked by the model verifier before any kernel runs, so these
// functions do no checking of their own.
#pragma once

#include <cstddef>
#include <cstdint>

#include "../fb.h"

namespace rbd {
namespace kernels {

struct Conv2dGeometry {
  std::uint32_t in_channels, in_height, in_width;
  std::uint32_t out_channels, out_height, out_width;
  std::uint32_t kernel, stride, padding;
};

// The output columns [lo, hi) of a stride-1 convolution whose input column
// x + kx - padding lies inside [0, in_width) (the fast kernels' padded path).
struct ColumnRange {
  std::uint32_t lo, hi;
};
inline ColumnRange valid_columns(const Conv2dGeometry& g, std::uint32_t kx) noexcept {
  const std::uint32_t lo = kx < g.padding ? g.padding - kx : 0u;
  const std::int64_t end = std::int64_t{g.in_width} + g.padding - kx;  // may be <= 0 for tiny inputs
  const std::uint32_t hi =
      end <= 0 ? 0u : (end < std::int64_t{g.out_width} ? static_cast<std::uint32_t>(end) : g.out_width);
  return {lo, hi};
}

// ---- float32 ----
// out[o][y][x] = b[o] + sum_{c,ky,kx} w[o][c][ky][kx] * in[c][y*s+ky-p][x*s+kx-p] (zero outside),
// summed in the order c, ky, kx.
void conv2d_f32(const Conv2dGeometry& g, const float* in, const float* w, const float* b, float* out) noexcept;
// The same result as conv2d_f32, bit for bit: each output summed in the same
// order, with loops the compiler vectorises across outputs (fast_f32.cpp).
void conv2d_f32_fast(const Conv2dGeometry& g, const float* in, const float* w, const float* b, float* out) noexcept;
// out[o] = b[o] + sum_i w[o][i] in[i], summed in the order i.
void dense_f32(std::uint32_t n_in, std::uint32_t n_out, const float* in, const float* w, const float* b,
               float* out) noexcept;
void activation_f32(schema::ActivationKind kind, float alpha, std::uint32_t n, float* x) noexcept;
// x[c][p] = x[c][p] * scale[c] + offset[c], in place.
void channel_affine_f32(std::uint32_t channels, std::uint32_t plane, const float* scale, const float* offset,
                        float* x) noexcept;

// ---- int8 ----
// Requantisation (the only rounding of the int8 path):
//   clamp(zp_out + ((acc * multiplier + 2^(shift-1)) >> shift), -128, 127), in int64.
// Inline: every int8 kernel calls it once per output.
// Signed right shift must be arithmetic (floor division by 2^s); C++20
// guarantees it and every supported compiler does it already.
// This assertion is the check of that shift, so it shifts a negative value.
// cppcheck-suppress shiftNegativeLHS
static_assert((-5 >> 1) == -3, "arithmetic right shift required");  // NOLINT(hicpp-signed-bitwise)
inline std::int8_t requantize(std::int32_t acc, std::int32_t multiplier, std::uint32_t shift,
                              std::int32_t zp_out) noexcept {
  const std::int64_t product = static_cast<std::int64_t>(acc) * static_cast<std::int64_t>(multiplier);
  const std::int64_t half = static_cast<std::int64_t>(std::uint64_t{1} << (shift - 1u));  // shift in [1, 62]
  // Arithmetic right shift of the signed product: floor division by 2^shift (docs/model-format.md).
  const std::int64_t rounded = (product + half) >> shift;  // NOLINT(hicpp-signed-bitwise)
  std::int64_t q = rounded + zp_out;
  q = q < -128 ? -128 : q;
  q = q > 127 ? 127 : q;
  return static_cast<std::int8_t>(q);
}
void conv2d_i8(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in, const std::int8_t* w,
               const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift, std::int32_t zp_out,
               std::int8_t* out) noexcept;
void dense_i8(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in, const std::int8_t* w,
              const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift, std::int32_t zp_out,
              std::int8_t* out) noexcept;
// The same result as conv2d_i8, bit for bit: conv2d_i8_avx512 where the
// CPU has it and the layer fits, conv2d_i8_portable otherwise.
void conv2d_i8_fast(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in, const std::int8_t* w,
                    const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift,
                    std::int32_t zp_out, std::int8_t* out) noexcept;
// Loops the compiler vectorises for any target (fast_i8.cpp says why any
// order gives the same integers).
void conv2d_i8_portable(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in, const std::int8_t* w,
                        const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift,
                        std::int32_t zp_out, std::int8_t* out) noexcept;
// x86-64 with AVX-512 F, VL, BW, DQ, VNNI and VBMI (x86_avx512.cpp):
// avx512_available() is true when the CPU has them (CPUID, checked once).
// Each *_avx512 kernel gives the reference's bits, or returns false without
// writing when the CPU lacks the instructions or the layer is outside the
// path (a convolution with stride other than 1, a kernel over 4 x 4, or
// larger than its stack buffers; a dense layer over 1024 inputs). The
// convolution uses about 27 KiB of stack.
bool avx512_available() noexcept;
bool conv2d_i8_avx512(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in, const std::int8_t* w,
                      const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift,
                      std::int32_t zp_out, std::int8_t* out) noexcept;
bool dense_i8_avx512(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                     const std::int8_t* w, const std::int32_t* b, const std::int32_t* multiplier,
                     const std::uint8_t* shift, std::int32_t zp_out, std::int8_t* out) noexcept;
bool dense_i8_to_f32_avx512(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                            const std::int8_t* w, const std::int32_t* b, const float* scale, float* out) noexcept;
bool lookup_i8_avx512(std::uint32_t n, const std::int8_t* table, std::int8_t* x) noexcept;
// The kernels the network runs: the AVX-512 kernel where it applies, the
// portable one otherwise (fast_i8.cpp).
void dense_i8_fast(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                   const std::int8_t* w, const std::int32_t* b, const std::int32_t* multiplier,
                   const std::uint8_t* shift, std::int32_t zp_out, std::int8_t* out) noexcept;
void dense_i8_to_f32_fast(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                          const std::int8_t* w, const std::int32_t* b, const float* scale, float* out) noexcept;
void lookup_i8_fast(std::uint32_t n, const std::int8_t* table, std::int8_t* x) noexcept;
// Dense with a float32 output: out[o] = float(acc[o]) * scale[o].
void dense_i8_to_f32(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                     const std::int8_t* w, const std::int32_t* b, const float* scale, float* out) noexcept;
// x[c][p] = requantize(bias[c] + w[c] (x[c][p] - zp_in)), in place.
void channel_affine_i8(std::uint32_t channels, std::uint32_t plane, std::int32_t zp_in, const std::int8_t* w,
                       const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift,
                       std::int32_t zp_out, std::int8_t* x) noexcept;
// x[i] = table[x[i] + 128].
void lookup_i8(std::uint32_t n, const std::int8_t* table, std::int8_t* x) noexcept;

// ---- kernels for one CPU family ----
// Each gives its reference kernel's bits, or returns false without writing
// when it does not apply: built for another target, the CPU lacks the
// instructions, the kernel choice (rbd/network.h) excludes them, or the
// layer is outside the kernel's path. The *_fast functions try them in turn
// and fall back on the portable kernels. Integer arguments are those of
// conv2d_i8 / dense_i8, float ones those of conv2d_f32 / dense_f32.
//
// x86-64 CPU features (x86_cpu.cpp): found once with CPUID and XGETBV
// (the instructions and the operating system's saving of their registers),
// whatever the kernel choice; 0 on other targets.
constexpr unsigned kX86Avx2 = 1u;        // AVX2
constexpr unsigned kX86Avx512F = 2u;     // AVX2 and AVX-512F
constexpr unsigned kX86Avx512Int8 = 4u;  // and AVX-512 VL, BW, DQ, VNNI, VBMI (x86_avx512.cpp)
constexpr unsigned kX86AvxVnni = 8u;     // AVX2 and AVX-VNNI (the VEX-encoded byte dot products)
unsigned x86_cpu_features() noexcept;
// x86-64 with AVX2 (x86_avx2.cpp), int8: the convolution with AVX-VNNI's
// byte dot products where the CPU has them and the choice allows.
bool conv2d_i8_avx2(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in, const std::int8_t* w,
                    const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift,
                    std::int32_t zp_out, std::int8_t* out) noexcept;
bool dense_i8_avx2(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                   const std::int8_t* w, const std::int32_t* b, const std::int32_t* multiplier,
                   const std::uint8_t* shift, std::int32_t zp_out, std::int8_t* out) noexcept;
bool lookup_i8_avx2(std::uint32_t n, const std::int8_t* table, std::int8_t* x) noexcept;
// x86-64 with AVX2 (x86_avx2.cpp; the AVX2 and AVX-512 int8 convolutions
// call it): the padded input of an int8 convolution as 32-bit words, word
// (c4, y, x) holding the bytes u = v + 128 of channels 4 c4 .. 4 c4 + 3 at
// padded pixel (y, x); zp_in + 128 (real 0) in the border, 0 for the
// channels past in_channels. ceil(C / 4) (H + 2 P) (W + 2 P) words.
void build_input_quads(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in,
                       std::uint32_t* quads) noexcept;
// x86-64 float32 with AVX-512F (x86_f32.cpp).
bool conv2d_f32_x86(const Conv2dGeometry& g, const float* in, const float* w, const float* b, float* out) noexcept;
bool dense_f32_x86(std::uint32_t n_in, std::uint32_t n_out, const float* in, const float* w, const float* b,
                   float* out) noexcept;
bool elu_f32_x86(float alpha, std::uint32_t n, float* x) noexcept;
// aarch64 with Advanced SIMD (arm_neon.cpp): int8 (with the dot-product
// instructions where the CPU has them) and float32.
bool conv2d_i8_neon(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in, const std::int8_t* w,
                    const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift,
                    std::int32_t zp_out, std::int8_t* out) noexcept;
bool dense_i8_neon(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                   const std::int8_t* w, const std::int32_t* b, const std::int32_t* multiplier,
                   const std::uint8_t* shift, std::int32_t zp_out, std::int8_t* out) noexcept;
bool conv2d_f32_neon(const Conv2dGeometry& g, const float* in, const float* w, const float* b, float* out) noexcept;
bool dense_f32_neon(std::uint32_t n_in, std::uint32_t n_out, const float* in, const float* w, const float* b,
                    float* out) noexcept;
bool elu_f32_neon(float alpha, std::uint32_t n, float* x) noexcept;
// Arm M-profile with the DSP extension, Cortex-M4/M7 (arm_dsp.cpp), int8.
bool conv2d_i8_dsp(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in, const std::int8_t* w,
                   const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift,
                   std::int32_t zp_out, std::int8_t* out) noexcept;
bool dense_i8_dsp(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                  const std::int8_t* w, const std::int32_t* b, const std::int32_t* multiplier,
                  const std::uint8_t* shift, std::int32_t zp_out, std::int8_t* out) noexcept;
// The float32 kernels the network runs: the CPU family's kernel where one
// applies, the portable one otherwise (fast_f32.cpp).
void dense_f32_fast(std::uint32_t n_in, std::uint32_t n_out, const float* in, const float* w, const float* b,
                    float* out) noexcept;
void activation_f32_fast(schema::ActivationKind kind, float alpha, std::uint32_t n, float* x) noexcept;

// ---- any element type ----
template <typename T>
void maxpool2d(std::uint32_t channels, std::uint32_t in_h, std::uint32_t in_w, std::uint32_t size, std::uint32_t stride,
               std::uint32_t out_h, std::uint32_t out_w, const T* in, T* out) noexcept {
  for (std::uint32_t c = 0; c < channels; ++c) {
    for (std::uint32_t y = 0; y < out_h; ++y) {
      for (std::uint32_t x = 0; x < out_w; ++x) {
        const T* window = in + (c * in_h + y * stride) * in_w + x * stride;
        T m = window[0];
        for (std::uint32_t ky = 0; ky < size; ++ky) {
          for (std::uint32_t kx = 0; kx < size; ++kx) {
            const T v = window[ky * in_w + kx];
            m = v > m ? v : m;
          }
        }
        out[(c * out_h + y) * out_w + x] = m;
      }
    }
  }
}

template <typename T>
void upsample_nearest(std::uint32_t channels, std::uint32_t in_h, std::uint32_t in_w, std::uint32_t factor, const T* in,
                      T* out) noexcept {
  const std::uint32_t out_h = in_h * factor;
  const std::uint32_t out_w = in_w * factor;
  for (std::uint32_t c = 0; c < channels; ++c) {
    for (std::uint32_t y = 0; y < out_h; ++y) {
      for (std::uint32_t x = 0; x < out_w; ++x) {
        out[(c * out_h + y) * out_w + x] = in[(c * in_h + y / factor) * in_w + x / factor];
      }
    }
  }
}

// The same outputs as maxpool2d, bit for bit: each output is the same
// sequence of comparisons (window[0], then row by row), with the paper's
// 2 x 2, stride 2 case as a loop over the output columns that the compiler
// vectorises, and maxpool2d itself otherwise.
template <typename T>
void maxpool2d_fast(std::uint32_t channels, std::uint32_t in_h, std::uint32_t in_w, std::uint32_t size,
                    std::uint32_t stride, std::uint32_t out_h, std::uint32_t out_w, const T* in, T* out) noexcept {
  if (size != 2u || stride != 2u) {
    maxpool2d(channels, in_h, in_w, size, stride, out_h, out_w, in, out);
    return;
  }
  for (std::uint32_t c = 0; c < channels; ++c) {
    for (std::uint32_t y = 0; y < out_h; ++y) {
      const T* row0 = in + (c * in_h + 2u * y) * in_w;
      const T* row1 = row0 + in_w;
      T* o = out + (c * out_h + y) * out_w;
      for (std::uint32_t x = 0; x < out_w; ++x) {
        const std::uint32_t x2 = 2u * x;
        T m = row0[x2];
        const T b = row0[x2 + 1u];
        m = b > m ? b : m;
        const T d = row1[x2];
        m = d > m ? d : m;
        const T e = row1[x2 + 1u];
        m = e > m ? e : m;
        o[x] = m;
      }
    }
  }
}

// The same outputs as upsample_nearest (only copies): each input row is
// widened once into the first of its `factor` output rows, which is then
// copied to the others, with no division per element.
template <typename T>
void upsample_nearest_fast(std::uint32_t channels, std::uint32_t in_h, std::uint32_t in_w, std::uint32_t factor,
                           const T* in, T* out) noexcept {
  const std::uint32_t out_w = in_w * factor;
  for (std::uint32_t c = 0; c < channels; ++c) {
    for (std::uint32_t y = 0; y < in_h; ++y) {
      const T* src = in + (c * in_h + y) * in_w;
      T* first = out + (c * in_h + y) * factor * out_w;
      for (std::uint32_t x = 0; x < in_w; ++x) {
        for (std::uint32_t f = 0; f < factor; ++f) {
          first[x * factor + f] = src[x];
        }
      }
      for (std::uint32_t r = 1; r < factor; ++r) {
        T* row = first + r * out_w;
        for (std::uint32_t x = 0; x < out_w; ++x) {
          row[x] = first[x];
        }
      }
    }
  }
}

}  // namespace kernels
}  // namespace rbd
