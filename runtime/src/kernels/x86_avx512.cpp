// int8 kernels with x86-64 AVX-512 (F, VL, BW, DQ, VNNI, VBMI), bit-identical
// to the reference kernels. Built on every target; on anything but x86-64,
// and on x86-64 CPUs without these instructions (found once at run time with
// CPUID), every function here returns false and the caller runs the
// portable kernels (fast_i8.cpp, reference_i8.cpp).
//
// The dot-product instruction. vpdpbusd adds to each int32 lane the four
// products of four unsigned bytes by four signed bytes. Our activations are
// signed, so each input v is fed as u = v + 128 in [0, 255] (one XOR of the
// sign bit), and the offset is taken out once per output channel:
//   acc = b + sum w (v - zp)  =  [b - (zp + 128) sum w]  +  sum w u.
// Why this is exact: the bracket is the bias plus terms w (u' - zp - 128),
// |.| <= 127 * 255 each, so the verifier's bound (|b| + fan_in * 127 * 255
// <= INT32_MAX, model.cpp) makes it an int32; each product w u fits the
// instruction's 16 bits (|w u| <= 127 * 255) and its four-term sums are
// formed in 32 bits without saturation. The vector additions wrap modulo
// 2^32, so every partial sum is the true one modulo 2^32, and the final sum,
// which equals the reference's int32 accumulator, is therefore exact.
//
// Convolution, one layer (stride 1, any padding):
//   1. quads: the input as 32-bit words, word (c4, y, x) holding the bytes
//      u of channels 4 c4 .. 4 c4 + 3 at (y, x), with the padding border
//      filled with zp + 128 (that is, real 0: w (u - zp - 128) = 0) and the
//      channels past in_channels with 0 (their weights are 0). 18 KiB at
//      most on the stack; larger layers use the portable kernel.
//   2. For each group of four output channels, the weights as the same
//      quads (w of the four channels of a quad at one (ky, kx)), and the
//      bracket above per channel.
//   3. For each block of output rows, int32 accumulators with the padded
//      input's row stride (as in fast_i8.cpp's unpadded path): for every
//      (c4, ky, kx), one vpdpbusd per eight accumulators and output channel.
//   4. Requantisation of eight outputs at a time in 64-bit lanes with the
//      reference's formula; the saturating int64 -> int8 conversion is the
//      reference's clamp to [-128, 127].
// Dense layers: one row of weights against the input, 64 bytes per
// vpdpbusd, with the same bracket. Activation tables: two 128-byte
// permutations (vpermi2b) and a blend on the index's top bit.
#include "reference.h"
#include "rbd/network.h"

#include "x86_intrinsics.h"

namespace rbd {
namespace kernels {

#if RBD_X86_INTRINSICS

RBD_X86_INTRINSICS_BEGIN  // x86_intrinsics.h says why
// NOLINTBEGIN(cppcoreguidelines-pro-type-reinterpret-cast)

// NOLINTNEXTLINE(cppcoreguidelines-macro-usage): an attribute, not a constant
#define RBD_AVX512_TARGET __attribute__((target("avx2,avx512f,avx512vl,avx512bw,avx512dq,avx512vnni,avx512vbmi")))

namespace {

constexpr std::uint32_t kLanes = 8;             // int32 lanes of one 256-bit vector
constexpr std::size_t vector_offset(std::uint32_t v) noexcept { return std::size_t{kLanes} * v; }
constexpr std::uint32_t kMaxQuadWords = 4608;   // the quads of one layer: 18 KiB
constexpr std::uint32_t kGroup = 4;             // output channels per pass over the quads
constexpr std::uint32_t kGroupWords = 256;      // accumulators per output channel: 4 x 1 KiB
constexpr std::uint32_t kMaxWeightQuads = 288;  // quads per output channel (c4 x K x K): 4 x 1152 bytes

struct Padded {
  std::uint32_t height, width;  // of the padded input
  std::uint32_t c4;             // input channel quads
};

__mmask64 first_bytes(std::uint32_t n) noexcept {  // the first min(n, 64) bytes
  return n >= 64u ? ~__mmask64{0} : (__mmask64{1} << n) - 1u;
}

// The sum of the sixteen int32 lanes (exact: callers' sums fit int32).
RBD_AVX512_TARGET std::int64_t sum_lanes(__m512i v) noexcept {
  alignas(64) std::int32_t lanes[16];
  _mm512_store_si512(lanes, v);
  std::int64_t sum = 0;
  for (const std::int32_t lane : lanes) {
    sum += lane;
  }
  return sum;
}

// The byte permutation that turns the weights of four input channels
// (four rows of K x K bytes, contiguous in the model's OIHW layout) into
// K x K quads: byte 4 t + j of the result is byte j K K + t of the rows.
// Built once per layer; K x K <= 16, so that four rows fit one vector.
RBD_AVX512_TARGET __m512i quad_permutation(std::uint32_t KK) noexcept {
  alignas(64) std::uint8_t index[64] = {};
  for (std::uint32_t t = 0; t < KK; ++t) {
    for (std::uint32_t j = 0; j < 4u; ++j) {
      index[4u * t + j] = static_cast<std::uint8_t>(j * KK + t);
    }
  }
  return _mm512_load_si512(index);
}

// The weights of one output channel as quads, in the order (c4, ky, kx),
// and the bracket b - (zp + 128) sum w (step 2 above).
RBD_AVX512_TARGET std::int32_t pack_weights(const Conv2dGeometry& g, std::uint32_t c4_count, const __m512i& permutation,
                                           const std::int8_t* w_o, std::int32_t bias, std::int32_t zp_in,
                                           std::uint32_t* wq) noexcept {
  const std::uint32_t KK = g.kernel * g.kernel;
  const __m512i ones = _mm512_set1_epi8(1);
  __m512i sums = _mm512_setzero_si512();
  for (std::uint32_t c4 = 0; c4 < c4_count; ++c4) {
    const std::uint32_t valid = g.in_channels - 4u * c4 < 4u ? g.in_channels - 4u * c4 : 4u;
    // Channels past in_channels read as zeros (masked load), so their bytes of the quads are 0.
    const __m512i rows = _mm512_maskz_loadu_epi8(first_bytes(valid * KK), w_o + static_cast<std::size_t>(4u * c4) * KK);
    const __m512i quads = _mm512_maskz_permutexvar_epi8(first_bytes(4u * KK), permutation, rows);
    _mm512_mask_storeu_epi8(wq + static_cast<std::size_t>(c4) * KK, first_bytes(4u * KK), quads);
    sums = _mm512_dpbusd_epi32(sums, ones, quads);  // sum of the weights, four per lane
  }
  const std::int64_t sum = sum_lanes(sums);  // |sum| <= 127 fan_in
  return static_cast<std::int32_t>(bias - static_cast<std::int64_t>(zp_in + 128) * sum);  // fits: see the top
}

struct Requant {
  std::int32_t multiplier;
  std::uint32_t shift;
  std::int32_t zp_out;
};

// out[x] = requantize(acc[x], ...) for x < n, eight at a time.
RBD_AVX512_TARGET void requantize_row(const std::int32_t* acc, std::uint32_t n, const Requant& rq,
                                    std::int8_t* out) noexcept {
  const __m512i multiplier = _mm512_set1_epi64(rq.multiplier);
  const auto half_value = static_cast<std::int64_t>(std::uint64_t{1} << (rq.shift - 1u));  // shift in [1, 62]
  const __m512i half = _mm512_set1_epi64(half_value);
  const __m512i zp = _mm512_set1_epi64(rq.zp_out);
  const __m128i count = _mm_cvtsi32_si128(static_cast<int>(rq.shift));
  for (std::uint32_t x = 0; x < n; x += kLanes) {
    const std::uint32_t left = n - x;
    const auto m = static_cast<__mmask8>(first_bytes(left));
    // Masked: the last row's accumulators may end within a vector.
    const __m512i a = _mm512_maskz_cvtepi32_epi64(0xFF, _mm256_maskz_loadu_epi32(m, acc + x));
    const __m512i product = _mm512_maskz_mul_epi32(0xFF, a, multiplier);  // signed 32 x 32 -> 64, exact
    const __m512i rounded = _mm512_maskz_sra_epi64(0xFF, _mm512_add_epi64(product, half), count);
    const __m512i q = _mm512_add_epi64(rounded, zp);
    _mm512_mask_cvtsepi64_storeu_epi8(out + x, m, q);  // saturating: the clamp to [-128, 127]
  }
}

// Steps 3 and 4 for one group of output channels.
struct GroupJob {
  std::uint32_t o, group;            // output channels o .. o + group - 1, group in [1, 4]
  const std::uint32_t* wq[kGroup];   // their weight quads (zero quads for missing channels)
  std::int32_t bracket[kGroup];
};

// V vectors of accumulators for each of the four output channels, held in
// registers over all K x K x c4 taps (4 V + 5 of the 32 vector registers),
// then stored to acc. offsets[t] is tap t's word offset in the quads.
template <std::uint32_t V>
RBD_AVX512_TARGET inline void accumulate_tile(const std::uint32_t* src, const std::uint32_t* offsets,
                                              std::uint32_t taps, const GroupJob& job, std::int32_t* const acc[kGroup]) noexcept {
  __m256i a[kGroup][V];
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    for (std::uint32_t v = 0; v < V; ++v) {
      a[j][v] = _mm256_set1_epi32(job.bracket[j]);
    }
  }
  for (std::uint32_t t = 0; t < taps; ++t) {
    const std::uint32_t* s = src + offsets[t];
    const __m256i w0 = _mm256_set1_epi32(static_cast<int>(job.wq[0][t]));
    const __m256i w1 = _mm256_set1_epi32(static_cast<int>(job.wq[1][t]));
    const __m256i w2 = _mm256_set1_epi32(static_cast<int>(job.wq[2][t]));
    const __m256i w3 = _mm256_set1_epi32(static_cast<int>(job.wq[3][t]));
    for (std::uint32_t v = 0; v < V; ++v) {
      const __m256i u = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(s + vector_offset(v)));
      a[0][v] = _mm256_dpbusd_epi32(a[0][v], u, w0);
      a[1][v] = _mm256_dpbusd_epi32(a[1][v], u, w1);
      a[2][v] = _mm256_dpbusd_epi32(a[2][v], u, w2);
      a[3][v] = _mm256_dpbusd_epi32(a[3][v], u, w3);
    }
  }
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    for (std::uint32_t v = 0; v < V; ++v) {
      _mm256_store_si256(reinterpret_cast<__m256i*>(acc[j] + vector_offset(v)), a[j][v]);
    }
  }
}

constexpr std::uint32_t kTileVectors = 6;

RBD_AVX512_TARGET void conv_group(const Conv2dGeometry& g, const Padded& pd, const std::uint32_t* quads,
                                  const std::uint32_t* offsets, const GroupJob& job, const std::int32_t* multiplier,
                                  const std::uint8_t* shift, std::int32_t zp_out, std::int8_t* out) noexcept {
  alignas(32) std::int32_t acc[kGroup][kGroupWords];
  const std::uint32_t W = pd.width;
  const std::uint32_t taps = pd.c4 * g.kernel * g.kernel;
  const std::uint32_t rows_per_block = kGroupWords / W;  // >= 1: checked by the caller
  for (std::uint32_t y0 = 0; y0 < g.out_height; y0 += rows_per_block) {
    const std::uint32_t rows = g.out_height - y0 < rows_per_block ? g.out_height - y0 : rows_per_block;
    const std::uint32_t n = (rows - 1u) * W + g.out_width;
    const std::uint32_t vectors = (n + kLanes - 1u) / kLanes;  // <= kGroupWords / kLanes
    const std::uint32_t* block = quads + static_cast<std::size_t>(y0) * W;
    std::uint32_t v = 0;
    for (; v + kTileVectors <= vectors; v += kTileVectors) {
      std::int32_t* const tile_acc[kGroup] = {acc[0] + vector_offset(v), acc[1] + vector_offset(v),
                                              acc[2] + vector_offset(v), acc[3] + vector_offset(v)};
      accumulate_tile<kTileVectors>(block + vector_offset(v), offsets, taps, job, tile_acc);
    }
    for (; v < vectors; ++v) {
      std::int32_t* const tile_acc[kGroup] = {acc[0] + vector_offset(v), acc[1] + vector_offset(v),
                                              acc[2] + vector_offset(v), acc[3] + vector_offset(v)};
      accumulate_tile<1>(block + vector_offset(v), offsets, taps, job, tile_acc);
    }
    for (std::uint32_t j = 0; j < job.group; ++j) {
      const std::uint32_t o = job.o + j;
      const Requant rq{multiplier[o], shift[o], zp_out};
      for (std::uint32_t r = 0; r < rows; ++r) {
        requantize_row(acc[j] + static_cast<std::size_t>(r) * W, g.out_width, rq,
                       out + (static_cast<std::size_t>(o) * g.out_height + y0 + r) * g.out_width);
      }
    }
  }
}

// One output of a dense layer: b + sum w (v - zp) over n inputs, from the
// inputs already offset to u = v + 128 (zero-filled to a multiple of 64).
RBD_AVX512_TARGET std::int32_t dense_accumulator(std::uint32_t n, const std::uint8_t* u, const std::int8_t* row,
                                                std::int32_t bias, std::int32_t zp_in) noexcept {
  const __m512i ones = _mm512_set1_epi8(1);
  __m512i wu = _mm512_setzero_si512();
  __m512i wsum = _mm512_setzero_si512();
  for (std::uint32_t i = 0; i < n; i += 64u) {
    const __m512i wv = _mm512_maskz_loadu_epi8(first_bytes(n - i), row + i);
    wu = _mm512_dpbusd_epi32(wu, _mm512_load_si512(u + i), wv);
    wsum = _mm512_dpbusd_epi32(wsum, ones, wv);
  }
  const std::int64_t bracket = bias - static_cast<std::int64_t>(zp_in + 128) * sum_lanes(wsum);
  // Both terms are int32 (see the top); their sum is the reference's accumulator.
  return static_cast<std::int32_t>(bracket + sum_lanes(wu));
}

constexpr std::uint32_t kMaxDenseInputs = 1024;

// The inputs of a dense layer as u = v + 128, zero-filled to a multiple of 64.
RBD_AVX512_TARGET void offset_inputs(std::uint32_t n, const std::int8_t* in, std::uint8_t* u) noexcept {
  const __m512i sign = _mm512_set1_epi8(static_cast<char>(0x80));
  for (std::uint32_t i = 0; i < n; i += 64u) {
    const __mmask64 m = first_bytes(n - i);
    _mm512_store_si512(u + i, _mm512_maskz_mov_epi8(m, _mm512_xor_si512(_mm512_maskz_loadu_epi8(m, in + i), sign)));
  }
}

}  // namespace

bool avx512_available() noexcept {
  return kernel_choice() == KernelChoice::kAuto && (x86_cpu_features() & kX86Avx512Int8) != 0u;
}

RBD_AVX512_TARGET bool conv2d_i8_avx512(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in,
                                        const std::int8_t* w, const std::int32_t* b, const std::int32_t* multiplier,
                                        const std::uint8_t* shift, std::int32_t zp_out, std::int8_t* out) noexcept {
  const Padded pd{g.in_height + 2u * g.padding, g.in_width + 2u * g.padding, (g.in_channels + 3u) / 4u};
  const std::uint32_t KK = g.kernel * g.kernel;
  // The quads plus one vector of slack: the last block's rounded-up vector
  // reads (and ignores) up to seven words past the last plane.
  const std::size_t quad_words = static_cast<std::size_t>(pd.c4) * pd.height * pd.width + kLanes;
  if (g.stride != 1u || KK > 16u || pd.width > kGroupWords || quad_words > kMaxQuadWords ||
      static_cast<std::size_t>(pd.c4) * KK > kMaxWeightQuads || !avx512_available()) {
    return false;
  }
  alignas(32) std::uint32_t quads[kMaxQuadWords];
  build_input_quads(g, in, zp_in, quads);  // x86_avx2.cpp
  for (std::size_t i = quad_words - kLanes; i < quad_words; ++i) {
    quads[i] = 0;
  }
  const __m512i permutation = quad_permutation(KK);
  std::uint32_t offsets[kMaxWeightQuads];  // tap (c4, ky, kx) -> word offset in the quads
  for (std::uint32_t c4 = 0, t = 0; c4 < pd.c4; ++c4) {
    for (std::uint32_t ky = 0; ky < g.kernel; ++ky) {
      for (std::uint32_t kx = 0; kx < g.kernel; ++kx, ++t) {
        offsets[t] = (c4 * pd.height + ky) * pd.width + kx;
      }
    }
  }
  std::uint32_t wq[kGroup][kMaxWeightQuads];
  const std::size_t weights_per_channel = static_cast<std::size_t>(g.in_channels) * KK;
  for (std::uint32_t o = 0; o < g.out_channels; o += kGroup) {
    GroupJob job{};
    job.o = o;
    job.group = g.out_channels - o < kGroup ? g.out_channels - o : kGroup;
    for (std::uint32_t j = 0; j < kGroup; ++j) {
      job.wq[j] = wq[j];
      if (j < job.group) {
        job.bracket[j] =
            pack_weights(g, pd.c4, permutation, w + (o + j) * weights_per_channel, b[o + j], zp_in, wq[j]);
      } else {
        for (std::uint32_t t = 0; t < pd.c4 * KK; ++t) {
          wq[j][t] = 0;
        }
        job.bracket[j] = 0;
      }
    }
    conv_group(g, pd, quads, offsets, job, multiplier, shift, zp_out, out);
  }
  return true;
}

bool dense_i8_avx512(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                     const std::int8_t* w, const std::int32_t* b, const std::int32_t* multiplier,
                     const std::uint8_t* shift, std::int32_t zp_out, std::int8_t* out) noexcept {
  if (n_in > kMaxDenseInputs || !avx512_available()) {
    return false;
  }
  alignas(64) std::uint8_t u[kMaxDenseInputs];
  offset_inputs(n_in, in, u);
  for (std::uint32_t o = 0; o < n_out; ++o) {
    const std::int32_t acc = dense_accumulator(n_in, u, w + static_cast<std::size_t>(o) * n_in, b[o], zp_in);
    out[o] = requantize(acc, multiplier[o], shift[o], zp_out);
  }
  return true;
}

bool dense_i8_to_f32_avx512(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                            const std::int8_t* w, const std::int32_t* b, const float* scale, float* out) noexcept {
  if (n_in > kMaxDenseInputs || !avx512_available()) {
    return false;
  }
  alignas(64) std::uint8_t u[kMaxDenseInputs];
  offset_inputs(n_in, in, u);
  for (std::uint32_t o = 0; o < n_out; ++o) {
    const std::int32_t acc = dense_accumulator(n_in, u, w + static_cast<std::size_t>(o) * n_in, b[o], zp_in);
    out[o] = static_cast<float>(acc) * scale[o];  // the reference's expression
  }
  return true;
}

RBD_AVX512_TARGET bool lookup_i8_avx512(std::uint32_t n, const std::int8_t* table, std::int8_t* x) noexcept {
  if (!avx512_available()) {
    return false;
  }
  // table[v + 128] = table[u] with u = v ^ 0x80 as a byte: the low seven
  // bits of u pick within a half, its top bit picks the half.
  const __m512i t0 = _mm512_loadu_si512(table);
  const __m512i t1 = _mm512_loadu_si512(table + 64);
  const __m512i t2 = _mm512_loadu_si512(table + 128);
  const __m512i t3 = _mm512_loadu_si512(table + 192);
  const __m512i sign = _mm512_set1_epi8(static_cast<char>(0x80));
  for (std::uint32_t i = 0; i < n; i += 64u) {
    const __mmask64 m = first_bytes(n - i);
    const __m512i u = _mm512_xor_si512(_mm512_maskz_loadu_epi8(m, x + i), sign);
    const __m512i low = _mm512_permutex2var_epi8(t0, u, t1);
    const __m512i high = _mm512_permutex2var_epi8(t2, u, t3);
    _mm512_mask_storeu_epi8(x + i, m, _mm512_mask_blend_epi8(_mm512_movepi8_mask(u), low, high));
  }
  return true;
}

RBD_X86_INTRINSICS_END

// NOLINTEND(cppcoreguidelines-pro-type-reinterpret-cast)
#else  // not x86-64: the portable kernels only

bool avx512_available() noexcept { return false; }

bool conv2d_i8_avx512(const Conv2dGeometry&, const std::int8_t*, std::int32_t, const std::int8_t*,
                      const std::int32_t*, const std::int32_t*, const std::uint8_t*, std::int32_t,
                      std::int8_t*) noexcept {
  return false;
}

bool dense_i8_avx512(std::uint32_t, std::uint32_t, const std::int8_t*, std::int32_t, const std::int8_t*,
                     const std::int32_t*, const std::int32_t*, const std::uint8_t*, std::int32_t,
                     std::int8_t*) noexcept {
  return false;
}

bool dense_i8_to_f32_avx512(std::uint32_t, std::uint32_t, const std::int8_t*, std::int32_t, const std::int8_t*,
                            const std::int32_t*, const float*, float*) noexcept {
  return false;
}

bool lookup_i8_avx512(std::uint32_t, const std::int8_t*, std::int8_t*) noexcept { return false; }

#endif

}  // namespace kernels
}  // namespace rbd
