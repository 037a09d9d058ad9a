// aarch64 Advanced SIMD (NEON) kernels, bit-identical to the reference
// kernels (reference_i8.cpp, reference_f32.cpp). Built on every target; on
// anything but aarch64 every function here returns false and the caller
// runs the portable kernels (fast_i8.cpp, fast_f32.cpp). Each kernel also
// declines when the kernel choice is kPortable (rbd/network.h) or the layer
// is outside its path, without writing.
//
// int8 convolution and dense layers: why any order is exact. Every term
// w (v - zp_in) and every partial sum of the reference's accumulator is an
// integer that int32 holds: the model verifier proves |b| + fan_in * 127 *
// 255 <= INT32_MAX before any kernel runs (model.cpp), with weights in
// [-127, 127] and |v - zp_in| <= 255; any partial sum in any order is the
// bias plus a subset of the terms, bounded by the same figure. So the sum
// does not depend on its order, and the kernels below add in whatever order
// suits the vectors.
//
// The widening path (any ARMv8-A CPU). d = v - zp_in is formed exactly in
// int16 by ssubl (both bytes widened, then subtracted), and smlal / smlal2
// add w d (w widened to int16, |w d| <= 32385) to int32 lanes. Each lane
// holds a partial sum of the reference's terms plus, in one lane, the bias.
//
// The dot-product path (FEAT_DotProd). sdot adds to each int32 lane the four
// products of four signed bytes by four signed bytes. v - zp_in does not fit
// a byte, so the input v itself is fed and the offset is taken out once per
// output channel:
//   acc = b + sum w (v - zp)  =  [b - zp sum w]  +  sum w v.
// The bracket: |zp sum w| <= 128 * 127 * fan_in <= 255 * 127 * fan_in, so
// |b| + |zp sum w| <= INT32_MAX (the verifier's bound): the bracket is an
// int32, computed in int64 and narrowed without loss. The sums of w v: each
// product is at most 127 * 128 in magnitude, each lane a sum of some of them,
// bounded by fan_in * 127 * 128 < INT32_MAX. The two int32 parts add to the
// reference's accumulator, which fits int32. The padding border is filled
// with v = zp (w zp - w zp = 0: the reference's skipped tap), and the
// channels past in_channels have weight 0.
//
// Requantisation: requantize() (reference.h) in 64-bit lanes, eight outputs
// at a time (requant8 below says why each step is the reference's).
//
// Convolution layout (stride 1, any padding): a band of input rows is
// staged on the stack with its padding border (value zp_in) for all input
// channels: bytes for the widening path, channel quads (the bytes of four
// channels at one pixel in one 32-bit word, interleaved with st4) for the
// dot-product path. For each group of four output channels and each output
// row, 4 x 16 int32 accumulators stay in registers over all (c, ky, kx) taps
// (16 output positions by 4 channels: widening, 8 positions by 2 halves x 4
// channels via smlal/smlal2 by element; dot product, 4 vectors of 4
// positions x 4 channels via sdot by element, the four channels' weight
// quads in one vector). Rows are rounded up to 8 positions; the extra lanes
// read the staged border and are not stored. Layers whose staged band or
// packed weights would exceed the stack buffers, and strides other than 1,
// are declined.
//
// float32 convolution and dense: vectorised across outputs. Each output is
// still summed in the reference's order, b, then (c, ky, kx) ascending
// (dense: b, then i ascending), with one fmul and one fadd per tap (vmulq,
// vaddq: never fmla, whose single rounding would change bits; the build's
// -ffp-contract=off keeps the compiler from fusing them). Convolution lanes
// hold output positions, 4 channels x up to 4 vectors of 4 positions in
// registers over all taps, the four channels' weights of a tap packed in
// one vector. Without padding the positions are flat indices y in_width + x
// (as in fast_f32.cpp's unpadded path), so a tile spans row ends and every
// tap is inside the image. With padding a tile covers part of one output
// row: output rows outside the image are skipped as a whole (all lanes
// share the row). A vector with a lane whose column falls outside the
// image loads four columns clamped into the row, moves the inside lanes'
// columns into place with a byte table look-up (tbl), and keeps the old
// accumulator in the lanes outside (bsl), as the reference skips the tap:
// adding w * 0 instead would turn an accumulated -0 into +0 (and inf * 0
// into NaN). (Kernels over 8 x 8 and rows under 4 columns gather such
// vectors element by element instead.) Dense lanes hold four outputs; the
// weight rows are transposed 4 x 4 in registers. The one difference from a
// scalar loop that could show: a product is formed as (input * weight)
// rather than (weight * input), which can only matter when both operands are
// NaNs with different payloads (the reference's own compiled operand order
// is not fixed either).
//
// ELU: detmath::exp (detmath.cpp) per lane, the same IEEE operations in the
// same order (the NaN, overflow and underflow tests as lane selections,
// round_to_int as truncation plus the half-way correction, the Horner
// polynomial, 2^k from exponent bits, the doubling for k = 128), then
// x > 0 ? x : alpha * (e - 1). Lanes of the special cases compute garbage
// that is discarded (no FP traps are enabled).
//
// Selection: NEON is part of ARMv8-A. The dot-product path runs when the CPU
// has it: on Linux getauxval(AT_HWCAP) & HWCAP_ASIMDDP, checked once;
// elsewhere when the compiler targets it (__ARM_FEATURE_DOTPROD). With GCC
// its functions carry target("arch=armv8.2-a+dotprod"), so the file builds
// for plain armv8-a; Clang builds it only when the whole file targets the
// extension (see RBD_NEON_DOTPROD below).
//
// Stack: the int8 convolution holds a 4 KiB staging band, 4 KiB of packed
// weights and 256 bytes of accumulators; the float convolution 4.5 KiB of
// packed weights, 256 bytes of results and 1152 bytes in a border tile. With
// GCC 12 -O3 (-fstack-usage) the deepest chains take about 9.2 KiB (int8
// convolution: conv_i8 8352 bytes, rows_wide 496, store_outputs 128) and
// 7.5 KiB (float32 convolution: conv2d_f32_neon 6960, f32_flat_group 672);
// the dense layers and ELU under 200 bytes.
#include "arm_neon.h"

#include "rbd/network.h"
#include "reference.h"

#if defined(__aarch64__) && (defined(__GNUC__) || defined(__clang__))
#include <arm_neon.h>  // NOLINT(readability-duplicate-include): the compiler's header, not ours

#include <atomic>
#include <cstring>
#if defined(__linux__)
#include <sys/auxv.h>
#endif
#endif

namespace rbd {
namespace kernels {

#if defined(__aarch64__) && (defined(__GNUC__) || defined(__clang__))

// Flight warnings vs the intrinsics: lane indices and vector types convert
// implicitly in the intrinsics' interface.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wold-style-cast"
#pragma GCC diagnostic ignored "-Wcast-align"
#pragma GCC diagnostic ignored "-Wsign-conversion"
#pragma GCC diagnostic ignored "-Wconversion"
// NOLINTBEGIN(cppcoreguidelines-pro-type-reinterpret-cast)

// The dot-product functions: GCC compiles them for armv8.2-a+dotprod within
// a plain armv8-a build. Clang (up to 15 at least) declares the sdot
// intrinsics only when the whole file targets the extension
// (__ARM_FEATURE_DOTPROD); without it the dot-product path is left out and
// the widening path runs.
#if defined(__ARM_FEATURE_DOTPROD) || !defined(__clang__)
// NOLINTBEGIN(cppcoreguidelines-macro-usage): an attribute and a feature switch, not constants
#define RBD_NEON_DOTPROD 1
#if defined(__clang__)
#define RBD_DOTPROD_TARGET
#else
#define RBD_DOTPROD_TARGET __attribute__((target("arch=armv8.2-a+dotprod")))
#endif
// NOLINTEND(cppcoreguidelines-macro-usage)
#endif

namespace {

constexpr std::uint32_t kGroup = 4;           // output channels per tile
constexpr std::uint32_t kTileWords = 16;      // int32 accumulators per channel and tile
constexpr std::uint32_t kStageBytes = 4096;   // staged input band
constexpr std::uint32_t kWeightBytes = 4096;  // packed weights of one group
constexpr std::uint32_t kMaxWideTaps = kWeightBytes / (kGroup * 2u);  // int16 x 4 per (c, ky, kx)
constexpr std::uint32_t kMaxDotTaps = kWeightBytes / (kGroup * 4u);   // 16 bytes per (c4, ky, kx)

bool neon_allowed() noexcept { return kernel_choice() != KernelChoice::kPortable; }

#if defined(RBD_NEON_DOTPROD)
bool detect_dotprod() noexcept {
#if defined(__linux__)
  constexpr unsigned long kHwcapAsimddp = 1ul << 20;  // HWCAP_ASIMDDP, <asm/hwcap.h>
  return (getauxval(AT_HWCAP) & kHwcapAsimddp) != 0u;
#elif defined(__ARM_FEATURE_DOTPROD)
  return true;
#else
  return false;
#endif
}
#endif

std::uint32_t min_u32(std::uint32_t a, std::uint32_t b) noexcept { return a < b ? a : b; }
std::uint32_t round8(std::uint32_t n) noexcept { return (n + 7u) & ~7u; }

// ---- int8 convolution ----

struct I8Conv {
  const Conv2dGeometry* g;
  const std::int8_t* in;
  std::int32_t zp_in;
  const std::int8_t* w;
  const std::int32_t* b;
  const std::int32_t* multiplier;
  const std::uint8_t* shift;
  std::int32_t zp_out;
  std::int8_t* out;
};

// The staged band: element (ch, r, xs) at (ch * rows + r) * width + xs, in
// bytes (widening) or channel-quad words (dot product); staged row r holds
// input row y0 + r - padding, column xs holds input column xs - padding.
struct Staging {
  std::uint32_t width;     // round8(out_width) + kernel - 1
  std::uint32_t rows;      // staged rows per channel: band + kernel - 1
  std::uint32_t band;      // output rows per band
  std::uint32_t channels;  // in_channels (widening) or channel quads (dot product)
  bool dot;
};

bool plan_conv(const Conv2dGeometry& g, bool dot, Staging* st) noexcept {
  if (g.stride != 1u || g.kernel == 0u || g.out_width == 0u || g.out_height == 0u || g.in_channels == 0u ||
      g.out_width > 4096u || g.kernel > 64u) {
    return false;
  }
  const std::uint32_t K = g.kernel;
  const std::uint32_t channels = dot ? (g.in_channels + 3u) / 4u : g.in_channels;
  const std::uint64_t width = std::uint64_t{round8(g.out_width)} + K - 1u;
  const std::uint64_t row_bytes = std::uint64_t{channels} * width * (dot ? 4u : 1u);
  const std::uint64_t taps = std::uint64_t{channels} * K * K;
  if (taps > (dot ? kMaxDotTaps : kMaxWideTaps) || row_bytes * K > kStageBytes) {
    return false;
  }
  const auto staged_rows = static_cast<std::uint32_t>(kStageBytes / row_bytes);  // >= K
  const std::uint32_t band = min_u32(staged_rows - (K - 1u), g.out_height);
  *st = Staging{static_cast<std::uint32_t>(width), band + K - 1u, band, channels, dot};
  return true;
}

// The input row of staged row r for band y0, or -1 outside the image.
std::int64_t input_row(const Conv2dGeometry& g, std::uint32_t y0, std::uint32_t r) noexcept {
  const std::int64_t iy = std::int64_t{y0} + r - g.padding;
  return (iy < 0 || iy >= std::int64_t{g.in_height}) ? -1 : iy;
}

void stage_bytes(const I8Conv& a, const Staging& st, std::uint32_t y0, std::int8_t* stage) noexcept {
  const Conv2dGeometry& g = *a.g;
  const auto pad = static_cast<std::int8_t>(a.zp_in);
  // Staged columns [P, P + copy) hold the input row, the others zp_in.
  const std::uint32_t left = min_u32(g.padding, st.width);
  const std::uint32_t copy = min_u32(g.in_width, st.width - left);
  for (std::uint32_t c = 0; c < g.in_channels; ++c) {
    for (std::uint32_t r = 0; r < st.rows; ++r) {
      std::int8_t* dst = stage + (static_cast<std::size_t>(c) * st.rows + r) * st.width;
      const std::int64_t iy = input_row(g, y0, r);
      if (iy < 0) {
        for (std::uint32_t xs = 0; xs < st.width; ++xs) {
          dst[xs] = pad;
        }
        continue;
      }
      const std::int8_t* src =
          a.in + (static_cast<std::size_t>(c) * g.in_height + static_cast<std::size_t>(iy)) * g.in_width;
      for (std::uint32_t xs = 0; xs < left; ++xs) {
        dst[xs] = pad;
      }
      for (std::uint32_t x = 0; x < copy; ++x) {
        dst[left + x] = src[x];
      }
      for (std::uint32_t xs = left + copy; xs < st.width; ++xs) {
        dst[xs] = pad;
      }
    }
  }
}

// One staged row of channel quads from four channel rows (rows[j]; channels
// past in_channels repeat a real one: their weights are 0).
void stage_quad_row(const Conv2dGeometry& g, const Staging& st, const std::int8_t* const rows[4], std::int8_t pad,
                    std::int8_t* dst) noexcept {
  const std::uint32_t P = g.padding;
  std::uint32_t xs = 0;
  while (xs < st.width) {
    if (xs >= P && xs + 16u <= P + g.in_width && xs + 16u <= st.width) {
      const std::uint32_t ix = xs - P;
      const int8x16x4_t q = {{vld1q_s8(rows[0] + ix), vld1q_s8(rows[1] + ix), vld1q_s8(rows[2] + ix),
                              vld1q_s8(rows[3] + ix)}};
      vst4q_s8(dst + 4u * static_cast<std::size_t>(xs), q);
      xs += 16u;
      continue;
    }
    const bool inside = xs >= P && xs - P < g.in_width;
    for (std::uint32_t j = 0; j < 4u; ++j) {
      dst[4u * static_cast<std::size_t>(xs) + j] = inside ? rows[j][xs - P] : pad;
    }
    ++xs;
  }
}

void stage_quads(const I8Conv& a, const Staging& st, std::uint32_t y0, std::int8_t* stage) noexcept {
  const Conv2dGeometry& g = *a.g;
  const auto pad = static_cast<std::int8_t>(a.zp_in);
  const std::size_t plane = static_cast<std::size_t>(g.in_height) * g.in_width;
  for (std::uint32_t c4 = 0; c4 < st.channels; ++c4) {
    for (std::uint32_t r = 0; r < st.rows; ++r) {
      std::int8_t* dst = stage + (static_cast<std::size_t>(c4) * st.rows + r) * st.width * 4u;
      const std::int64_t iy = input_row(g, y0, r);
      if (iy < 0) {
        for (std::size_t i = 0; i < std::size_t{4} * st.width; ++i) {
          dst[i] = pad;
        }
        continue;
      }
      const std::int8_t* rows[4];
      for (std::uint32_t j = 0; j < 4u; ++j) {
        const std::uint32_t c = 4u * c4 + j < g.in_channels ? 4u * c4 + j : 4u * c4;
        rows[j] = a.in + c * plane + static_cast<std::size_t>(iy) * g.in_width;
      }
      stage_quad_row(g, st, rows, pad, dst);
    }
  }
}

// One group of output channels o .. o + group - 1 (group in [1, 4]).
struct GroupJob {
  std::uint32_t o, group;
  std::int32_t bias[kGroup];  // b (widening) or b - zp sum w (dot product); 0 for missing channels
};

// Widening weights: int16 x 4 per tap (c, ky, kx), one per output channel.
void pack_wide(const I8Conv& a, GroupJob* job, std::int16_t* wp) noexcept {
  const Conv2dGeometry& g = *a.g;
  const std::size_t per_channel = static_cast<std::size_t>(g.in_channels) * g.kernel * g.kernel;
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    const bool real = j < job->group;
    job->bias[j] = real ? a.b[job->o + j] : 0;
    const std::int8_t* w_o = a.w + (job->o + (real ? j : 0u)) * per_channel;
    for (std::size_t t = 0; t < per_channel; ++t) {
      wp[t * kGroup + j] = static_cast<std::int16_t>(real ? w_o[t] : 0);
    }
  }
}

// Dot-product weights: 16 bytes per tap (c4, ky, kx), byte 4 j + i the
// weight of output channel j for input channel 4 c4 + i; the bracket.
void pack_dot(const I8Conv& a, const Staging& st, GroupJob* job, std::int8_t* wq) noexcept {
  const Conv2dGeometry& g = *a.g;
  const std::uint32_t KK = g.kernel * g.kernel;
  const std::size_t per_channel = static_cast<std::size_t>(g.in_channels) * KK;
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    const bool real = j < job->group;
    const std::int8_t* w_o = a.w + (job->o + (real ? j : 0u)) * per_channel;
    std::int64_t sum = 0;
    for (std::uint32_t c4 = 0; c4 < st.channels; ++c4) {
      for (std::uint32_t i = 0; i < 4u; ++i) {
        const std::uint32_t c = 4u * c4 + i;
        for (std::uint32_t t = 0; t < KK; ++t) {
          const std::int8_t v = (real && c < g.in_channels) ? w_o[static_cast<std::size_t>(c) * KK + t] : std::int8_t{0};
          wq[(static_cast<std::size_t>(c4) * KK + t) * 16u + std::size_t{4} * j + i] = v;
          sum += v;
        }
      }
    }
    // Fits int32: see the top of the file.
    job->bias[j] = real ? static_cast<std::int32_t>(a.b[job->o + j] - std::int64_t{a.zp_in} * sum) : 0;
  }
}

struct TileJob {
  const std::int8_t* base;  // staged element (0, ry, x0)
  const void* weights;
  const GroupJob* group;
  const Staging* st;
  std::uint32_t kernel;
  std::int8_t zp;
};

// V vectors of 8 positions x 4 channels, 2 V x 4 int32x4 accumulators in
// registers over all taps; acc[j * 16 + x] afterwards. KC = 3 unrolls the
// paper's 3 x 3 kernels.
template <std::uint32_t V, std::uint32_t KC>
inline void wide_tile(const TileJob& t, std::int32_t* acc) noexcept {
  int32x4_t a[kGroup][2u * V];
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    for (std::uint32_t v = 0; v < 2u * V; ++v) {
      a[j][v] = vdupq_n_s32(t.group->bias[j]);
    }
  }
  const int8x8_t zp = vdup_n_s8(t.zp);
  const auto* wp = static_cast<const std::int16_t*>(t.weights);
  const std::uint32_t K = KC != 0u ? KC : t.kernel;  // KC: the kernel size known at compile time, or 0
  for (std::uint32_t c = 0; c < t.st->channels; ++c) {
    for (std::uint32_t ky = 0; ky < K; ++ky) {
      const std::int8_t* row = t.base + (static_cast<std::size_t>(c) * t.st->rows + ky) * t.st->width;
      for (std::uint32_t kx = 0; kx < K; ++kx, wp += kGroup) {
        const int16x4_t wv = vld1_s16(wp);
#pragma GCC unroll 4
        for (std::uint32_t v = 0; v < V; ++v) {
          const int16x8_t d = vsubl_s8(vld1_s8(row + kx + std::size_t{8} * v), zp);  // v - zp_in, exact
          a[0][2u * v] = vmlal_lane_s16(a[0][2u * v], vget_low_s16(d), wv, 0);
          a[0][2u * v + 1u] = vmlal_high_lane_s16(a[0][2u * v + 1u], d, wv, 0);
          a[1][2u * v] = vmlal_lane_s16(a[1][2u * v], vget_low_s16(d), wv, 1);
          a[1][2u * v + 1u] = vmlal_high_lane_s16(a[1][2u * v + 1u], d, wv, 1);
          a[2][2u * v] = vmlal_lane_s16(a[2][2u * v], vget_low_s16(d), wv, 2);
          a[2][2u * v + 1u] = vmlal_high_lane_s16(a[2][2u * v + 1u], d, wv, 2);
          a[3][2u * v] = vmlal_lane_s16(a[3][2u * v], vget_low_s16(d), wv, 3);
          a[3][2u * v + 1u] = vmlal_high_lane_s16(a[3][2u * v + 1u], d, wv, 3);
        }
      }
    }
  }
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    for (std::uint32_t v = 0; v < 2u * V; ++v) {
      vst1q_s32(acc + std::size_t{kTileWords} * j + std::size_t{4} * v, a[j][v]);
    }
  }
}

#if defined(RBD_NEON_DOTPROD)
// V vectors of 4 positions x 4 channels with sdot by element.
template <std::uint32_t V, std::uint32_t KC>
RBD_DOTPROD_TARGET inline void dot_tile(const TileJob& t, std::int32_t* acc) noexcept {
  int32x4_t a[kGroup][V];
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    for (std::uint32_t v = 0; v < V; ++v) {
      a[j][v] = vdupq_n_s32(t.group->bias[j]);
    }
  }
  const auto* wq = static_cast<const std::int8_t*>(t.weights);
  const std::uint32_t K = KC != 0u ? KC : t.kernel;  // KC: the kernel size known at compile time, or 0
  for (std::uint32_t c4 = 0; c4 < t.st->channels; ++c4) {
    for (std::uint32_t ky = 0; ky < K; ++ky) {
      const std::int8_t* row = t.base + (static_cast<std::size_t>(c4) * t.st->rows + ky) * t.st->width * 4u;
      for (std::uint32_t kx = 0; kx < K; ++kx, wq += 16) {
        const int8x16_t wv = vld1q_s8(wq);
#pragma GCC unroll 4
        for (std::uint32_t v = 0; v < V; ++v) {
          const int8x16_t u = vld1q_s8(row + std::size_t{4} * (kx + 4u * v));
          a[0][v] = vdotq_laneq_s32(a[0][v], u, wv, 0);
          a[1][v] = vdotq_laneq_s32(a[1][v], u, wv, 1);
          a[2][v] = vdotq_laneq_s32(a[2][v], u, wv, 2);
          a[3][v] = vdotq_laneq_s32(a[3][v], u, wv, 3);
        }
      }
    }
  }
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    for (std::uint32_t v = 0; v < V; ++v) {
      vst1q_s32(acc + std::size_t{kTileWords} * j + std::size_t{4} * v, a[j][v]);
    }
  }
}

#endif  // RBD_NEON_DOTPROD

// requantize() (reference.h) of eight accumulators in 64-bit lanes: the
// exact product, + 2^(shift - 1), the arithmetic shift right (sshl by
// -shift truncates toward minus infinity, as >> does), + zp_out, and the
// clamp to [-128, 127] as saturating narrowings 64 -> 32 -> 16 -> 8 bits
// (each saturation is monotone, so the three together are the clamp).
struct Requant {
  int32x4_t multiplier;
  int64x2_t half, shift, zp;
};

Requant requant_for(std::int32_t multiplier, std::uint32_t shift, std::int32_t zp_out) noexcept {
  const auto half = static_cast<std::int64_t>(std::uint64_t{1} << (shift - 1u));  // shift in [1, 62]
  return Requant{vdupq_n_s32(multiplier), vdupq_n_s64(half), vdupq_n_s64(-static_cast<std::int64_t>(shift)),
                 vdupq_n_s64(zp_out)};
}

int32x4_t requant4(int32x4_t acc, const Requant& rq) noexcept {
  const int64x2_t lo = vshlq_s64(vaddq_s64(vmull_s32(vget_low_s32(acc), vget_low_s32(rq.multiplier)), rq.half), rq.shift);
  const int64x2_t hi = vshlq_s64(vaddq_s64(vmull_high_s32(acc, rq.multiplier), rq.half), rq.shift);
  return vqmovn_high_s64(vqmovn_s64(vaddq_s64(lo, rq.zp)), vaddq_s64(hi, rq.zp));
}

int8x8_t requant8(const std::int32_t* acc, const Requant& rq) noexcept {
  const int16x4_t lo = vqmovn_s32(requant4(vld1q_s32(acc), rq));
  const int16x4_t hi = vqmovn_s32(requant4(vld1q_s32(acc + 4), rq));
  return vqmovn_s16(vcombine_s16(lo, hi));
}

// Requantises n <= 16 positions of output row y from x0 for the group's channels.
void store_outputs(const I8Conv& a, const GroupJob& job, std::uint32_t y, std::uint32_t x0, std::uint32_t n,
                   const std::int32_t* acc) noexcept {
  const Conv2dGeometry& g = *a.g;
  for (std::uint32_t j = 0; j < job.group; ++j) {
    const std::uint32_t o = job.o + j;
    const Requant rq = requant_for(a.multiplier[o], a.shift[o], a.zp_out);
    std::int8_t* dst = a.out + (static_cast<std::size_t>(o) * g.out_height + y) * g.out_width + x0;
    const std::int32_t* src = acc + std::size_t{kTileWords} * j;
    if (n == 16u) {
      vst1q_s8(dst, vcombine_s8(requant8(src, rq), requant8(src + 8, rq)));
      continue;
    }
    alignas(16) std::int8_t q[kTileWords];
    vst1_s8(q, requant8(src, rq));
    if (n > 8u) {
      vst1_s8(q + 8, requant8(src + 8, rq));  // written by the tile only when it had 16 positions
    }
    for (std::uint32_t x = 0; x < n; ++x) {
      dst[x] = q[x];
    }
  }
}

// One band's output rows for one group: tiles of 16 positions, then 8.
void rows_wide(const I8Conv& a, const Staging& st, const GroupJob& job, const std::int8_t* stage,
               const std::int16_t* wp, std::uint32_t y0, std::uint32_t rows) noexcept {
  alignas(16) std::int32_t acc[kGroup * kTileWords];
  const std::uint32_t out_w = a.g->out_width;
  const std::uint32_t width = round8(out_w);
  const bool three = a.g->kernel == 3u;
  for (std::uint32_t ry = 0; ry < rows; ++ry) {
    for (std::uint32_t x0 = 0; x0 < width;) {
      const TileJob t{stage + static_cast<std::size_t>(ry) * st.width + x0, wp, &job, &st, a.g->kernel,
                      static_cast<std::int8_t>(a.zp_in)};
      const std::uint32_t n = x0 + 16u <= width ? 16u : 8u;
      if (n == 16u) {
        three ? wide_tile<2, 3>(t, acc) : wide_tile<2, 0>(t, acc);
      } else {
        three ? wide_tile<1, 3>(t, acc) : wide_tile<1, 0>(t, acc);
      }
      store_outputs(a, job, y0 + ry, x0, min_u32(n, out_w - x0), acc);
      x0 += n;
    }
  }
}

#if defined(RBD_NEON_DOTPROD)
RBD_DOTPROD_TARGET void rows_dot(const I8Conv& a, const Staging& st, const GroupJob& job, const std::int8_t* stage,
                                 const std::int8_t* wq, std::uint32_t y0, std::uint32_t rows) noexcept {
  alignas(16) std::int32_t acc[kGroup * kTileWords];
  const std::uint32_t out_w = a.g->out_width;
  const std::uint32_t width = round8(out_w);
  const bool three = a.g->kernel == 3u;
  for (std::uint32_t ry = 0; ry < rows; ++ry) {
    for (std::uint32_t x0 = 0; x0 < width;) {
      const TileJob t{stage + (static_cast<std::size_t>(ry) * st.width + x0) * 4u, wq, &job, &st, a.g->kernel,
                      static_cast<std::int8_t>(a.zp_in)};
      const std::uint32_t n = x0 + 16u <= width ? 16u : 8u;
      if (n == 16u) {
        three ? dot_tile<4, 3>(t, acc) : dot_tile<4, 0>(t, acc);
      } else {
        three ? dot_tile<2, 3>(t, acc) : dot_tile<2, 0>(t, acc);
      }
      store_outputs(a, job, y0 + ry, x0, min_u32(n, out_w - x0), acc);
      x0 += n;
    }
  }
}
#else
// Never called: dotprod_cpu() is false without the dot-product code.
void rows_dot(const I8Conv& /*a*/, const Staging& /*st*/, const GroupJob& /*job*/, const std::int8_t* /*stage*/,
              const std::int8_t* /*wq*/, std::uint32_t /*y0*/, std::uint32_t /*rows*/) noexcept {}
#endif

bool conv_i8(const I8Conv& a, bool dot) noexcept {
  Staging st{};
  if (!neon_allowed() || !plan_conv(*a.g, dot, &st)) {
    return false;
  }
  alignas(16) std::int8_t stage[kStageBytes];
  alignas(16) std::int16_t weights[kWeightBytes / 2u];
  const Conv2dGeometry& g = *a.g;
  for (std::uint32_t y0 = 0; y0 < g.out_height; y0 += st.band) {
    const std::uint32_t rows = min_u32(st.band, g.out_height - y0);
    if (dot) {
      stage_quads(a, st, y0, stage);
    } else {
      stage_bytes(a, st, y0, stage);
    }
    for (std::uint32_t o = 0; o < g.out_channels; o += kGroup) {
      GroupJob job{o, min_u32(kGroup, g.out_channels - o), {0, 0, 0, 0}};
      if (dot) {
        auto* wq = reinterpret_cast<std::int8_t*>(weights);  // byte access: allowed aliasing
        pack_dot(a, st, &job, wq);
        rows_dot(a, st, job, stage, wq, y0, rows);
      } else {
        pack_wide(a, &job, weights);
        rows_wide(a, st, job, stage, weights, y0, rows);
      }
    }
  }
  return true;
}

// ---- int8 dense ----

std::int32_t dense_acc_wide(std::uint32_t n, const std::int8_t* in, const std::int8_t* row, std::int32_t bias,
                            std::int32_t zp_in) noexcept {
  const int8x8_t zp = vdup_n_s8(static_cast<std::int8_t>(zp_in));
  const int8x16_t zpq = vdupq_n_s8(static_cast<std::int8_t>(zp_in));
  int32x4_t a0 = vdupq_n_s32(0);
  int32x4_t a1 = a0;
  int32x4_t a2 = a0;
  int32x4_t a3 = a0;
  std::uint32_t i = 0;
  for (; i + 16u <= n; i += 16u) {
    const int8x16_t v = vld1q_s8(in + i);
    const int8x16_t wv = vld1q_s8(row + i);
    const int16x8_t d_lo = vsubl_s8(vget_low_s8(v), zp);
    const int16x8_t d_hi = vsubl_high_s8(v, zpq);
    const int16x8_t w_lo = vmovl_s8(vget_low_s8(wv));
    const int16x8_t w_hi = vmovl_high_s8(wv);
    a0 = vmlal_s16(a0, vget_low_s16(w_lo), vget_low_s16(d_lo));
    a1 = vmlal_high_s16(a1, w_lo, d_lo);
    a2 = vmlal_s16(a2, vget_low_s16(w_hi), vget_low_s16(d_hi));
    a3 = vmlal_high_s16(a3, w_hi, d_hi);
  }
  // Every lane and every sum of lanes is a partial sum of the terms: int32.
  std::int32_t acc = bias + vaddvq_s32(vaddq_s32(vaddq_s32(a0, a1), vaddq_s32(a2, a3)));
  for (; i < n; ++i) {
    acc += static_cast<std::int32_t>(row[i]) * (static_cast<std::int32_t>(in[i]) - zp_in);
  }
  return acc;
}

#if defined(RBD_NEON_DOTPROD)
RBD_DOTPROD_TARGET std::int32_t dense_acc_dot(std::uint32_t n, const std::int8_t* in, const std::int8_t* row,
                                             std::int32_t bias, std::int32_t zp_in) noexcept {
  const int8x16_t ones = vdupq_n_s8(1);
  int32x4_t wv_sum = vdupq_n_s32(0);
  int32x4_t w_sum = wv_sum;
  std::uint32_t i = 0;
  for (; i + 16u <= n; i += 16u) {
    const int8x16_t wv = vld1q_s8(row + i);
    wv_sum = vdotq_s32(wv_sum, wv, vld1q_s8(in + i));
    w_sum = vdotq_s32(w_sum, wv, ones);
  }
  // bracket = b - zp sum w and sum w v are int32 (top of the file).
  const std::int64_t bracket = bias - std::int64_t{zp_in} * vaddvq_s32(w_sum);
  std::int32_t acc = static_cast<std::int32_t>(bracket + vaddvq_s32(wv_sum));
  for (; i < n; ++i) {
    acc += static_cast<std::int32_t>(row[i]) * (static_cast<std::int32_t>(in[i]) - zp_in);
  }
  return acc;
}
#else
std::int32_t dense_acc_dot(std::uint32_t /*n*/, const std::int8_t* /*in*/, const std::int8_t* /*row*/,
                           std::int32_t /*bias*/, std::int32_t /*zp_in*/) noexcept {
  return 0;  // never called: dotprod_cpu() is false without the dot-product code
}
#endif

struct I8Dense {
  std::uint32_t n_in, n_out;
  const std::int8_t* in;
  std::int32_t zp_in;
  const std::int8_t* w;
  const std::int32_t* b;
  const std::int32_t* multiplier;
  const std::uint8_t* shift;
  std::int32_t zp_out;
  std::int8_t* out;
};

bool dense_i8_run(const I8Dense& d, bool dot) noexcept {
  if (!neon_allowed()) {
    return false;
  }
  for (std::uint32_t o = 0; o < d.n_out; ++o) {
    const std::int8_t* row = d.w + static_cast<std::size_t>(o) * d.n_in;
    const std::int32_t acc =
        dot ? dense_acc_dot(d.n_in, d.in, row, d.b[o], d.zp_in) : dense_acc_wide(d.n_in, d.in, row, d.b[o], d.zp_in);
    d.out[o] = requantize(acc, d.multiplier[o], d.shift[o], d.zp_out);
  }
  return true;
}

bool dotprod_cpu() noexcept {
#if defined(RBD_NEON_DOTPROD)
  // 0: not yet known, 1: absent, 2: present. Constant-initialised (no guard);
  // relaxed, since every thread that detects finds the same answer.
  static std::atomic<int> state{0};
  int known = state.load(std::memory_order_relaxed);
  if (known == 0) {
    known = detect_dotprod() ? 2 : 1;
    state.store(known, std::memory_order_relaxed);
  }
  return known == 2;
#else
  return false;
#endif
}

// ---- float32 convolution ----

struct F32Conv {
  const Conv2dGeometry* g;
  const float* in;
  const float* w;
  const float* b;
  float* out;
};

struct F32Weights;
struct F32Tile {
  std::uint32_t o, group;  // output channels o .. o + group - 1
  std::uint32_t y, x0;     // output row, first position
  const F32Weights* weights;
};

// The four inputs row[ix0 .. ix0 + 3] with 0 outside [0, width), and the
// mask of the lanes inside.
float32x4_t gather(const float* row, std::int64_t ix0, std::uint32_t width, uint32x4_t* inside) noexcept {
  float v[4];
  std::uint32_t m[4];
  for (std::uint32_t l = 0; l < 4u; ++l) {
    const std::int64_t ix = ix0 + l;
    const bool ok = ix >= 0 && ix < std::int64_t{width};
    v[l] = ok ? row[ix] : 0.0f;
    m[l] = ok ? ~0u : 0u;
  }
  *inside = vld1q_u32(m);
  return vld1q_f32(v);
}

// The four output channels' weights for each tap: packed as one vector per
// tap (k: 4 floats at 4 k) when the layer has at most kMaxF32Taps taps,
// else read from the four rows. Missing channels repeat a real one (their
// lanes are not stored).
constexpr std::uint32_t kMaxF32Taps = 288;  // 4.5 KiB: the paper's 32-channel 3 x 3 layers
struct F32Weights {
  const float* w[kGroup];
  const float* packed;  // nullptr: read from w[j]
};

F32Weights group_weights(const F32Conv& a, std::uint32_t o, std::uint32_t group, float* packed) noexcept {
  const std::size_t per_channel = static_cast<std::size_t>(a.g->in_channels) * a.g->kernel * a.g->kernel;
  F32Weights wj{};
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    wj.w[j] = a.w + (o + (j < group ? j : 0u)) * per_channel;
  }
  wj.packed = per_channel <= kMaxF32Taps ? packed : nullptr;
  if (wj.packed != nullptr) {
    for (std::size_t k = 0; k < per_channel; ++k) {
      for (std::uint32_t j = 0; j < kGroup; ++j) {
        packed[kGroup * k + j] = wj.w[j][k];
      }
    }
  }
  return wj;
}

float32x4_t tap_weights(const F32Weights& wj, std::size_t k) noexcept {
  if (wj.packed != nullptr) {
    return vld1q_f32(wj.packed + kGroup * k);
  }
  float32x4_t wv = vdupq_n_f32(wj.w[0][k]);
  wv = vsetq_lane_f32(wj.w[1][k], wv, 1);
  wv = vsetq_lane_f32(wj.w[2][k], wv, 2);
  return vsetq_lane_f32(wj.w[3][k], wv, 3);
}

// acc[j][v] += s * (weight j of wv), for the four channels j of the group:
// one product and one sum per lane, in that order (vmulq then vaddq).
template <std::uint32_t V>
inline void f32_add_products(float32x4_t (&acc)[kGroup][V], std::uint32_t v, float32x4_t s,
                             float32x4_t wv) noexcept {
  acc[0][v] = vaddq_f32(acc[0][v], vmulq_laneq_f32(s, wv, 0));
  acc[1][v] = vaddq_f32(acc[1][v], vmulq_laneq_f32(s, wv, 1));
  acc[2][v] = vaddq_f32(acc[2][v], vmulq_laneq_f32(s, wv, 2));
  acc[3][v] = vaddq_f32(acc[3][v], vmulq_laneq_f32(s, wv, 3));
}

// The same in the lanes of `inside` only; the others keep their sums (the
// reference skips their taps).
template <std::uint32_t V>
inline void f32_add_products_kept(float32x4_t (&acc)[kGroup][V], std::uint32_t v, float32x4_t s, float32x4_t wv,
                                  uint32x4_t inside) noexcept {
  acc[0][v] = vbslq_f32(inside, vaddq_f32(acc[0][v], vmulq_laneq_f32(s, wv, 0)), acc[0][v]);
  acc[1][v] = vbslq_f32(inside, vaddq_f32(acc[1][v], vmulq_laneq_f32(s, wv, 1)), acc[1][v]);
  acc[2][v] = vbslq_f32(inside, vaddq_f32(acc[2][v], vmulq_laneq_f32(s, wv, 2)), acc[2][v]);
  acc[3][v] = vbslq_f32(inside, vaddq_f32(acc[3][v], vmulq_laneq_f32(s, wv, 3)), acc[3][v]);
}

// The K taps (ky, 0 .. K - 1) of one input row for the tile's V vectors,
// whose lanes all read inside the row: row + kx + 4 v, in the order of kx.
template <std::uint32_t V>
inline __attribute__((always_inline)) void f32_row_taps(float32x4_t (&acc)[kGroup][V], const float* row,
                                                        const F32Weights& wj, std::size_t k0,
                                                        std::uint32_t K) noexcept {
  for (std::uint32_t kx = 0; kx < K; ++kx) {
    const float32x4_t wv = tap_weights(wj, k0 + kx);
#pragma GCC unroll 4
    for (std::uint32_t v = 0; v < V; ++v) {
      const float32x4_t s = vld1q_f32(row + kx + std::size_t{4} * v);
      f32_add_products<V>(acc, v, s, wv);
    }
  }
}

template <std::uint32_t V>
void f32_init(const F32Conv& a, const F32Tile& t, float32x4_t (&acc)[kGroup][V]) noexcept {
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    for (std::uint32_t v = 0; v < V; ++v) {
      acc[j][v] = vdupq_n_f32(a.b[t.o + (j < t.group ? j : 0u)]);
    }
  }
}

template <std::uint32_t V>
void f32_keep(const float32x4_t (&acc)[kGroup][V], float* res) noexcept {
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    for (std::uint32_t v = 0; v < V; ++v) {
      vst1q_f32(res + std::size_t{kTileWords} * j + std::size_t{4} * v, acc[j][v]);
    }
  }
}

// Whether every tap of the tile's lanes reads inside the input row.
bool f32_inside(const Conv2dGeometry& g, std::uint32_t x0, std::uint32_t positions) noexcept {
  return x0 >= g.padding && std::uint64_t{x0} + positions + g.kernel - 1u <= std::uint64_t{g.in_width} + g.padding;
}

// V vectors of 4 positions x 4 channels in registers over all taps, in the
// reference's order per lane; res[j * 16 + x] afterwards. Every lane's
// every column tap inside the input row (f32_inside); rows outside the
// image are skipped, as the reference does. KC = 3 unrolls 3 x 3 kernels.
template <std::uint32_t V, std::uint32_t KC>
void f32_tile_inside(const F32Conv& a, const F32Tile& t, float* res) noexcept {
  const Conv2dGeometry& g = *a.g;
  const std::uint32_t K = KC != 0u ? KC : g.kernel;
  const F32Weights& wj = *t.weights;
  float32x4_t acc[kGroup][V];
  f32_init<V>(a, t, acc);
  for (std::uint32_t c = 0; c < g.in_channels; ++c) {
    for (std::uint32_t ky = 0; ky < K; ++ky) {
      const std::int64_t iy = std::int64_t{t.y} + ky - g.padding;
      if (iy < 0 || iy >= std::int64_t{g.in_height}) {
        continue;  // the reference skips the tap in every lane
      }
      const float* row = a.in +
                         (static_cast<std::size_t>(c) * g.in_height + static_cast<std::size_t>(iy)) * g.in_width +
                         (t.x0 - g.padding);
      const std::size_t k0 = (static_cast<std::size_t>(c) * K + ky) * K;
      f32_row_taps<V>(acc, row, wj, k0, K);
    }
  }
  f32_keep<V>(acc, res);
}

// The same at a border: a vector with a lane whose tap falls outside the
// input row computes it from a gathered vector, and bsl keeps the old
// accumulator in the lanes outside (the reference skips those taps).
template <std::uint32_t V>
void f32_tile_border(const F32Conv& a, const F32Tile& t, float* res) noexcept {
  const Conv2dGeometry& g = *a.g;
  const std::uint32_t K = g.kernel;
  const F32Weights& wj = *t.weights;
  float32x4_t acc[kGroup][V];
  f32_init<V>(a, t, acc);
  for (std::uint32_t c = 0; c < g.in_channels; ++c) {
    for (std::uint32_t ky = 0; ky < K; ++ky) {
      const std::int64_t iy = std::int64_t{t.y} + ky - g.padding;
      if (iy < 0 || iy >= std::int64_t{g.in_height}) {
        continue;
      }
      const float* row = a.in + (static_cast<std::size_t>(c) * g.in_height + static_cast<std::size_t>(iy)) * g.in_width;
      const std::size_t k0 = (static_cast<std::size_t>(c) * K + ky) * K;
      for (std::uint32_t kx = 0; kx < K; ++kx) {
        const float32x4_t wv = tap_weights(wj, k0 + kx);
#pragma GCC unroll 4
        for (std::uint32_t v = 0; v < V; ++v) {
          const std::int64_t ix0 = std::int64_t{t.x0} + std::int64_t{4} * v + kx - g.padding;
          if (ix0 >= 0 && ix0 + 4 <= std::int64_t{g.in_width}) {
            const float32x4_t s = vld1q_f32(row + ix0);
            f32_add_products<V>(acc, v, s, wv);
            continue;
          }
          uint32x4_t inside;
          const float32x4_t s = gather(row, ix0, g.in_width, &inside);
          f32_add_products_kept<V>(acc, v, s, wv, inside);
        }
      }
    }
  }
  f32_keep<V>(acc, res);
}

// The same at a border, for kernels up to kMaxEdgeKernel and input rows of
// at least 4 columns. A vector whose four columns are inside the row loads
// them directly. A vector with a lane outside (bit 8 v + kx of partial)
// loads the four columns from base (clamped into the row), moves each
// inside lane's column into place with a byte table look-up (tbl; 0 in the
// lanes outside) and keeps the old accumulator in the lanes outside (bsl),
// as the reference skips the tap there. Stack: the masks, tables and
// bases, 1152 bytes for V = 4.
constexpr std::uint32_t kMaxEdgeKernel = 8;
template <std::uint32_t V>
struct EdgeMasks {
  uint32x4_t lanes[V][kMaxEdgeKernel];
  uint8x16_t table[V][kMaxEdgeKernel];
  std::int64_t base[V][kMaxEdgeKernel];
  std::uint32_t partial;  // bit 8 v + kx: some lane of vector v is outside at tap kx
};

// Vector v at tap kx: lane l reads column ix_first + 4 v + kx + l.
template <std::uint32_t V>
void edge_vector(const Conv2dGeometry& g, std::int64_t ix_first, std::uint32_t v, std::uint32_t kx,
                 EdgeMasks<V>* m) noexcept {
  const std::int64_t ix0 = ix_first + std::int64_t{4} * v + kx;
  const std::int64_t last = std::int64_t{g.in_width} - 4;  // >= 0: checked by the caller
  const std::int64_t base = ix0 < 0 ? 0 : (ix0 > last ? last : ix0);
  std::uint32_t lane[4];
  std::uint8_t table[16];
  bool all = true;
  for (std::uint32_t l = 0; l < 4u; ++l) {
    const std::int64_t ix = ix0 + l;
    const bool ok = ix >= 0 && ix < std::int64_t{g.in_width};
    lane[l] = ok ? ~0u : 0u;
    all = all && ok;
    for (std::uint32_t byte = 0; byte < 4u; ++byte) {  // out-of-range index 0xFF: tbl gives 0
      table[4u * l + byte] = ok ? static_cast<std::uint8_t>(4 * (ix - base) + byte) : std::uint8_t{0xFF};
    }
  }
  m->lanes[v][kx] = vld1q_u32(lane);
  m->table[v][kx] = vld1q_u8(table);
  m->base[v][kx] = base;
  m->partial |= all ? 0u : 1u << (v * kMaxEdgeKernel + kx);  // V <= 4, kx < 8: 32 bits
}

// acc[j][v] += s * w_j in every lane, or only in the lanes of *keep.
template <std::uint32_t V>
inline void edge_step(float32x4_t (&acc)[kGroup][V], std::uint32_t v, float32x4_t s, float32x4_t wv,
                      const uint32x4_t* keep) noexcept {
  if (keep == nullptr) {
    f32_add_products<V>(acc, v, s, wv);
  } else {
    f32_add_products_kept<V>(acc, v, s, wv, *keep);
  }
}

template <std::uint32_t V>
void edge_setup(const Conv2dGeometry& g, std::uint32_t K, std::int64_t ix_first, EdgeMasks<V>* m) noexcept {
  for (std::uint32_t v = 0; v < V; ++v) {
    for (std::uint32_t kx = 0; kx < K; ++kx) {
      edge_vector<V>(g, ix_first, v, kx, m);
    }
  }
}

// The four columns of vector v at tap kx (lanes outside: 0), and the lane
// mask to apply (nullptr: all lanes inside).
template <std::uint32_t V>
inline float32x4_t edge_load(const float* row, const EdgeMasks<V>& m, std::uint32_t v, std::uint32_t kx,
                             std::int64_t ix0, const uint32x4_t** keep) noexcept {
  if (((m.partial >> (v * kMaxEdgeKernel + kx)) & 1u) == 0u) {
    *keep = nullptr;
    return vld1q_f32(row + ix0);
  }
  *keep = &m.lanes[v][kx];
  return vreinterpretq_f32_u8(vqtbl1q_u8(vreinterpretq_u8_f32(vld1q_f32(row + m.base[v][kx])), m.table[v][kx]));
}

template <std::uint32_t V, std::uint32_t KC>
void f32_tile_edge(const F32Conv& a, const F32Tile& t, float* res) noexcept {
  const Conv2dGeometry& g = *a.g;
  const std::uint32_t K = KC != 0u ? KC : g.kernel;
  const std::int64_t ix_first = std::int64_t{t.x0} - g.padding;
  const F32Weights& wj = *t.weights;
  EdgeMasks<V> m{};
  edge_setup<V>(g, K, ix_first, &m);
  float32x4_t acc[kGroup][V];
  f32_init<V>(a, t, acc);
  for (std::uint32_t c = 0; c < g.in_channels; ++c) {
    for (std::uint32_t ky = 0; ky < K; ++ky) {
      const std::int64_t iy = std::int64_t{t.y} + ky - g.padding;
      if (iy < 0 || iy >= std::int64_t{g.in_height}) {
        continue;
      }
      const float* row = a.in + (static_cast<std::size_t>(c) * g.in_height + static_cast<std::size_t>(iy)) * g.in_width;
      const std::size_t k0 = (static_cast<std::size_t>(c) * K + ky) * K;
      for (std::uint32_t kx = 0; kx < K; ++kx) {
        const float32x4_t wv = tap_weights(wj, k0 + kx);
#pragma GCC unroll 4
        for (std::uint32_t v = 0; v < V; ++v) {
          const uint32x4_t* keep = nullptr;
          const float32x4_t s = edge_load<V>(row, m, v, kx, ix_first + std::int64_t{4} * v + kx, &keep);
          edge_step<V>(acc, v, s, wv, keep);
        }
      }
    }
  }
  f32_keep<V>(acc, res);
}

void f32_store(const F32Conv& a, const F32Tile& t, std::uint32_t n, const float* res) noexcept {
  const Conv2dGeometry& g = *a.g;
  for (std::uint32_t j = 0; j < t.group; ++j) {
    float* dst = a.out + (static_cast<std::size_t>(t.o + j) * g.out_height + t.y) * g.out_width + t.x0;
    for (std::uint32_t x = 0; x < n; ++x) {
      dst[x] = res[j * kTileWords + x];
    }
  }
}

template <std::uint32_t V>
void f32_tile(const F32Conv& a, const F32Tile& t, float* res) noexcept {
  if (!f32_inside(*a.g, t.x0, 4u * V)) {
    if (a.g->kernel == 3u && a.g->in_width >= 4u) {
      f32_tile_edge<V, 3>(a, t, res);
    } else if (a.g->kernel <= kMaxEdgeKernel && a.g->in_width >= 4u) {
      f32_tile_edge<V, 0>(a, t, res);
    } else {
      f32_tile_border<V>(a, t, res);
    }
  } else if (a.g->kernel == 3u) {
    f32_tile_inside<V, 3>(a, t, res);
  } else {
    f32_tile_inside<V, 0>(a, t, res);
  }
}

// Tiles of 16, 8 or 4 positions: inside the row without checks, at the
// borders with them.
void f32_row(const F32Conv& a, const F32Weights& wj, std::uint32_t o, std::uint32_t group, std::uint32_t y) noexcept {
  alignas(16) float res[kGroup * kTileWords];
  const std::uint32_t out_w = a.g->out_width;
  for (std::uint32_t x0 = 0; x0 < out_w;) {
    const F32Tile t{o, group, y, x0, &wj};
    const std::uint32_t left = out_w - x0;
    const std::uint32_t n = left >= 16u ? 16u : (left >= 8u ? 8u : 4u);
    if (n == 16u) {
      f32_tile<4>(a, t, res);
    } else if (n == 8u) {
      f32_tile<2>(a, t, res);
    } else {
      f32_tile<1>(a, t, res);
    }
    f32_store(a, t, min_u32(n, left), res);
    x0 += n;
  }
}

// Padding 0: output (y, x) as the flat index p = y in_width + x, whose tap
// (c, ky, kx) reads input p + ky in_width + kx of plane c, so that a tile
// of 16 consecutive p spans row ends (as fast_f32.cpp's unpadded path).
// Lanes with p % in_width >= out_width are computed and not stored. For
// p < (out_height - 1) in_width + out_width every read is inside the plane.
template <std::uint32_t V, std::uint32_t KC>
void f32_flat_tile(const F32Conv& a, const F32Tile& t, float* res) noexcept {
  const Conv2dGeometry& g = *a.g;
  const std::uint32_t K = KC != 0u ? KC : g.kernel;
  const std::size_t plane = static_cast<std::size_t>(g.in_height) * g.in_width;
  const F32Weights& wj = *t.weights;
  float32x4_t acc[kGroup][V];
  f32_init<V>(a, t, acc);
  for (std::uint32_t c = 0; c < g.in_channels; ++c) {
    for (std::uint32_t ky = 0; ky < K; ++ky) {
      const float* row = a.in + c * plane + static_cast<std::size_t>(ky) * g.in_width + t.x0;
      const std::size_t k0 = (static_cast<std::size_t>(c) * K + ky) * K;
      f32_row_taps<V>(acc, row, wj, k0, K);
    }
  }
  f32_keep<V>(acc, res);
}

template <std::uint32_t V>
void f32_flat(const F32Conv& a, const F32Tile& t, float* res) noexcept {
  if (a.g->kernel == 3u) {
    f32_flat_tile<V, 3>(a, t, res);
  } else {
    f32_flat_tile<V, 0>(a, t, res);
  }
}

// Stores the n lanes from flat index t.x0 that are outputs.
void f32_flat_store(const F32Conv& a, const F32Tile& t, std::uint32_t n, const float* res) noexcept {
  const Conv2dGeometry& g = *a.g;
  std::uint32_t y = t.x0 / g.in_width;
  std::uint32_t x = t.x0 % g.in_width;
  for (std::uint32_t l = 0; l < n; ++l) {
    if (x < g.out_width) {
      for (std::uint32_t j = 0; j < t.group; ++j) {
        a.out[(static_cast<std::size_t>(t.o + j) * g.out_height + y) * g.out_width + x] =
            res[std::size_t{kTileWords} * j + l];
      }
    }
    if (++x == g.in_width) {
      x = 0;
      ++y;
    }
  }
}

// The flat positions [0, n) of one group, n = (out_height - 1) in_width +
// out_width >= 4, in tiles of 16, 8 and 4; the last tile may start before
// the previous one ends (it recomputes the same bits).
void f32_flat_group(const F32Conv& a, const F32Weights& wj, std::uint32_t o, std::uint32_t group) noexcept {
  alignas(16) float res[kGroup * kTileWords];
  const Conv2dGeometry& g = *a.g;
  const std::uint32_t n = (g.out_height - 1u) * g.in_width + g.out_width;
  for (std::uint32_t x0 = 0; x0 < n;) {
    const std::uint32_t left = n - x0;
    const std::uint32_t count = left >= 16u ? 16u : (left >= 8u ? 8u : 4u);
    const F32Tile t{o, group, 0, left >= 4u ? x0 : n - 4u, &wj};
    if (count == 16u) {
      f32_flat<4>(a, t, res);
    } else if (count == 8u) {
      f32_flat<2>(a, t, res);
    } else {
      f32_flat<1>(a, t, res);
    }
    f32_flat_store(a, t, count, res);
    x0 += count;
  }
}

// ---- float32 dense ----

// Four outputs o .. o + 3: lanes are outputs, the weights transposed 4 x 4.
void dense_f32_four(std::uint32_t n_in, const float* in, const float* w, const float* b, float* out) noexcept {
  const float* r0 = w;
  const float* r1 = w + n_in;
  const float* r2 = w + 2u * static_cast<std::size_t>(n_in);
  const float* r3 = w + 3u * static_cast<std::size_t>(n_in);
  float32x4_t acc = vld1q_f32(b);
  std::uint32_t i = 0;
  for (; i + 4u <= n_in; i += 4u) {
    const float32x4_t t0 = vtrn1q_f32(vld1q_f32(r0 + i), vld1q_f32(r1 + i));  // r0[0] r1[0] r0[2] r1[2]
    const float32x4_t t1 = vtrn2q_f32(vld1q_f32(r0 + i), vld1q_f32(r1 + i));  // r0[1] r1[1] r0[3] r1[3]
    const float32x4_t t2 = vtrn1q_f32(vld1q_f32(r2 + i), vld1q_f32(r3 + i));
    const float32x4_t t3 = vtrn2q_f32(vld1q_f32(r2 + i), vld1q_f32(r3 + i));
    const float32x4_t c0 =
        vreinterpretq_f32_f64(vtrn1q_f64(vreinterpretq_f64_f32(t0), vreinterpretq_f64_f32(t2)));
    const float32x4_t c1 =
        vreinterpretq_f32_f64(vtrn1q_f64(vreinterpretq_f64_f32(t1), vreinterpretq_f64_f32(t3)));
    const float32x4_t c2 =
        vreinterpretq_f32_f64(vtrn2q_f64(vreinterpretq_f64_f32(t0), vreinterpretq_f64_f32(t2)));
    const float32x4_t c3 =
        vreinterpretq_f32_f64(vtrn2q_f64(vreinterpretq_f64_f32(t1), vreinterpretq_f64_f32(t3)));
    const float32x4_t x = vld1q_f32(in + i);
    acc = vaddq_f32(acc, vmulq_laneq_f32(c0, x, 0));
    acc = vaddq_f32(acc, vmulq_laneq_f32(c1, x, 1));
    acc = vaddq_f32(acc, vmulq_laneq_f32(c2, x, 2));
    acc = vaddq_f32(acc, vmulq_laneq_f32(c3, x, 3));
  }
  for (; i < n_in; ++i) {
    float col[4] = {r0[i], r1[i], r2[i], r3[i]};
    acc = vaddq_f32(acc, vmulq_n_f32(vld1q_f32(col), in[i]));
  }
  vst1q_f32(out, acc);
}

// ---- ELU ----

// detmath::exp per lane (detmath.cpp), the same operations in the same order.
float32x4_t exp_lanes(float32x4_t x) noexcept {
  const uint32x4_t nan = vmvnq_u32(vceqq_f32(x, x));
  const uint32x4_t over = vcgtq_f32(x, vdupq_n_f32(88.72283f));
  const uint32x4_t under = vcltq_f32(x, vdupq_n_f32(-87.33654f));
  const float32x4_t t = vmulq_f32(x, vdupq_n_f32(1.442695041e+00f));
  // round_to_int(t), |t| <= 128 in the lanes kept: truncation, then the half-way correction.
  int32x4_t k = vcvtq_s32_f32(t);
  const float32x4_t frac = vsubq_f32(t, vcvtq_f32_s32(k));
  k = vsubq_s32(k, vreinterpretq_s32_u32(vcgeq_f32(frac, vdupq_n_f32(0.5f))));  // mask -1: + 1
  k = vaddq_s32(k, vreinterpretq_s32_u32(vcleq_f32(frac, vdupq_n_f32(-0.5f))));  // mask -1: - 1
  const float32x4_t kf = vcvtq_f32_s32(k);
  const float32x4_t r = vsubq_f32(vsubq_f32(x, vmulq_f32(kf, vdupq_n_f32(6.93359375e-01f))),
                                  vmulq_f32(kf, vdupq_n_f32(-2.121944400e-04f)));
  float32x4_t p = vdupq_n_f32(1.984126984e-04f);
  p = vaddq_f32(vmulq_f32(p, r), vdupq_n_f32(1.388888889e-03f));
  p = vaddq_f32(vmulq_f32(p, r), vdupq_n_f32(8.333333333e-03f));
  p = vaddq_f32(vmulq_f32(p, r), vdupq_n_f32(4.166666667e-02f));
  p = vaddq_f32(vmulq_f32(p, r), vdupq_n_f32(1.666666667e-01f));
  p = vaddq_f32(vmulq_f32(p, r), vdupq_n_f32(0.5f));
  p = vaddq_f32(vmulq_f32(p, r), vdupq_n_f32(1.0f));
  p = vaddq_f32(vmulq_f32(p, r), vdupq_n_f32(1.0f));
  const int32x4_t k_bounded = vminq_s32(k, vdupq_n_s32(127));
  const float32x4_t scale = vreinterpretq_f32_s32(vshlq_n_s32(vaddq_s32(k_bounded, vdupq_n_s32(127)), 23));
  p = vmulq_f32(p, scale);
  p = vbslq_f32(vcgtq_s32(k, vdupq_n_s32(127)), vmulq_f32(p, vdupq_n_f32(2.0f)), p);
  p = vbslq_f32(under, vdupq_n_f32(0.0f), p);
  p = vbslq_f32(over, vdupq_n_f32(__builtin_huge_valf()), p);
  return vbslq_f32(nan, x, p);
}

float32x4_t elu_lanes(float32x4_t x, float32x4_t alpha) noexcept {
  const float32x4_t e = exp_lanes(x);
  const float32x4_t neg = vmulq_f32(alpha, vsubq_f32(e, vdupq_n_f32(1.0f)));
  return vbslq_f32(vcgtq_f32(x, vdupq_n_f32(0.0f)), x, neg);
}

}  // namespace

namespace neon {

bool dotprod_available() noexcept { return neon_allowed() && dotprod_cpu(); }

bool conv2d_i8_path(Int8Path path, const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in,
                    const std::int8_t* w, const std::int32_t* b, const std::int32_t* multiplier,
                    const std::uint8_t* shift, std::int32_t zp_out, std::int8_t* out) noexcept {
  const bool dot = path == Int8Path::kDotProduct;
  if (dot && !dotprod_cpu()) {
    return false;
  }
  return conv_i8(I8Conv{&g, in, zp_in, w, b, multiplier, shift, zp_out, out}, dot);
}

bool dense_i8_path(Int8Path path, std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                   const std::int8_t* w, const std::int32_t* b, const std::int32_t* multiplier,
                   const std::uint8_t* shift, std::int32_t zp_out, std::int8_t* out) noexcept {
  const bool dot = path == Int8Path::kDotProduct;
  if (dot && !dotprod_cpu()) {
    return false;
  }
  return dense_i8_run(I8Dense{n_in, n_out, in, zp_in, w, b, multiplier, shift, zp_out, out}, dot);
}

}  // namespace neon

// out is written through I8Conv.
// NOLINTBEGIN(readability-non-const-parameter)
bool conv2d_i8_neon(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in, const std::int8_t* w,
                    const std::int32_t* b, const std::int32_t* multiplier, const std::uint8_t* shift,
                    std::int32_t zp_out, std::int8_t* out) noexcept {
  // NOLINTEND(readability-non-const-parameter)
  const I8Conv a{&g, in, zp_in, w, b, multiplier, shift, zp_out, out};
  return (dotprod_cpu() && conv_i8(a, true)) || conv_i8(a, false);
}

bool dense_i8_neon(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                   const std::int8_t* w, const std::int32_t* b, const std::int32_t* multiplier,
                   const std::uint8_t* shift, std::int32_t zp_out, std::int8_t* out) noexcept {
  return dense_i8_run(I8Dense{n_in, n_out, in, zp_in, w, b, multiplier, shift, zp_out, out}, dotprod_cpu());
}

// NOLINTNEXTLINE(readability-non-const-parameter): out is written through F32Conv
bool conv2d_f32_neon(const Conv2dGeometry& g, const float* in, const float* w, const float* b, float* out) noexcept {
  if (!neon_allowed() || g.stride != 1u || g.kernel == 0u) {
    return false;
  }
  const F32Conv a{&g, in, w, b, out};
  alignas(16) float packed[kGroup * kMaxF32Taps];
  // Padding 0 and at least one vector of flat positions: the flat tiles.
  const bool flat = g.padding == 0u && g.out_height != 0u &&
                    std::uint64_t{g.out_height - 1u} * g.in_width + g.out_width >= 4u &&
                    std::uint64_t{g.in_height} * g.in_width <= 0xffffffffu;
  for (std::uint32_t o = 0; o < g.out_channels; o += kGroup) {
    const std::uint32_t group = min_u32(kGroup, g.out_channels - o);
    const F32Weights wj = group_weights(a, o, group, packed);
    if (flat) {
      f32_flat_group(a, wj, o, group);
      continue;
    }
    for (std::uint32_t y = 0; y < g.out_height; ++y) {
      f32_row(a, wj, o, group, y);
    }
  }
  return true;
}

bool dense_f32_neon(std::uint32_t n_in, std::uint32_t n_out, const float* in, const float* w, const float* b,
                    float* out) noexcept {
  if (!neon_allowed()) {
    return false;
  }
  std::uint32_t o = 0;
  for (; o + 4u <= n_out; o += 4u) {
    dense_f32_four(n_in, in, w + static_cast<std::size_t>(o) * n_in, b + o, out + o);
  }
  for (; o < n_out; ++o) {  // the reference loop for the last outputs
    float acc = b[o];
    const float* row = w + static_cast<std::size_t>(o) * n_in;
    for (std::uint32_t i = 0; i < n_in; ++i) {
      acc += row[i] * in[i];
    }
    out[o] = acc;
  }
  return true;
}

bool elu_f32_neon(float alpha, std::uint32_t n, float* x) noexcept {
  if (!neon_allowed()) {
    return false;
  }
  const float32x4_t a = vdupq_n_f32(alpha);
  std::uint32_t i = 0;
  for (; i + 4u <= n; i += 4u) {
    vst1q_f32(x + i, elu_lanes(vld1q_f32(x + i), a));
  }
  if (i < n) {
    float tail[4] = {0.0f, 0.0f, 0.0f, 0.0f};
    std::memcpy(tail, x + i, (n - i) * sizeof(float));
    vst1q_f32(tail, elu_lanes(vld1q_f32(tail), a));
    std::memcpy(x + i, tail, (n - i) * sizeof(float));
  }
  return true;
}

#pragma GCC diagnostic pop

// NOLINTEND(cppcoreguidelines-pro-type-reinterpret-cast)
#else  // not aarch64: the portable kernels only

namespace neon {

bool dotprod_available() noexcept { return false; }

bool conv2d_i8_path(Int8Path /*path*/, const Conv2dGeometry& /*g*/, const std::int8_t* /*in*/,
                    std::int32_t /*zp_in*/, const std::int8_t* /*w*/, const std::int32_t* /*b*/,
                    const std::int32_t* /*multiplier*/, const std::uint8_t* /*shift*/, std::int32_t /*zp_out*/,
                    std::int8_t* /*out*/) noexcept {
  return false;
}

bool dense_i8_path(Int8Path /*path*/, std::uint32_t /*n_in*/, std::uint32_t /*n_out*/, const std::int8_t* /*in*/,
                   std::int32_t /*zp_in*/, const std::int8_t* /*w*/, const std::int32_t* /*b*/,
                   const std::int32_t* /*multiplier*/, const std::uint8_t* /*shift*/, std::int32_t /*zp_out*/,
                   std::int8_t* /*out*/) noexcept {
  return false;
}

}  // namespace neon

bool conv2d_i8_neon(const Conv2dGeometry& /*g*/, const std::int8_t* /*in*/, std::int32_t /*zp_in*/,
                    const std::int8_t* /*w*/, const std::int32_t* /*b*/, const std::int32_t* /*multiplier*/,
                    const std::uint8_t* /*shift*/, std::int32_t /*zp_out*/, std::int8_t* /*out*/) noexcept {
  return false;
}
bool dense_i8_neon(std::uint32_t /*n_in*/, std::uint32_t /*n_out*/, const std::int8_t* /*in*/, std::int32_t /*zp_in*/,
                   const std::int8_t* /*w*/, const std::int32_t* /*b*/, const std::int32_t* /*multiplier*/,
                   const std::uint8_t* /*shift*/, std::int32_t /*zp_out*/, std::int8_t* /*out*/) noexcept {
  return false;
}
bool conv2d_f32_neon(const Conv2dGeometry& /*g*/, const float* /*in*/, const float* /*w*/, const float* /*b*/,
                     float* /*out*/) noexcept {
  return false;
}
bool dense_f32_neon(std::uint32_t /*n_in*/, std::uint32_t /*n_out*/, const float* /*in*/, const float* /*w*/,
                    const float* /*b*/, float* /*out*/) noexcept {
  return false;
}
bool elu_f32_neon(float /*alpha*/, std::uint32_t /*n*/, float* /*x*/) noexcept { return false; }

#endif

}  // namespace kernels
}  // namespace rbd
