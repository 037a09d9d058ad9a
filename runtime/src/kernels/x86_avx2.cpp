// int8 kernels with x86-64 AVX2, bit-identical to the reference kernels
// (reference_i8.cpp), for the x86-64 CPUs without AVX-512 VNNI (and for
// every kernel choice but kPortable). Built on every target; on anything but
// x86-64 and on CPUs without AVX2 (x86_cpu.cpp) both functions return false.
//
// The multiply. AVX2 has no byte dot product that is exact here (vpmaddubsw
// saturates its 16-bit pair sums, and u w + u' w' reaches 2 x 255 x 127),
// so the kernels multiply 16-bit values: vpmaddwd adds to each int32 lane
// the two products of two pairs of int16, as CMSIS-NN's smlad does on
// Cortex-M. The activations enter as d = v - zp_in in [-255, 255] and the
// weights as int16 in [-127, 127]: every product fits int32 (|d w| <=
// 32385), and so does every pair sum (<= 64770; vpmaddwd's one overflow,
// both pairs -32768 x -32768, cannot occur). The additions wrap modulo 2^32,
// so every partial sum is the true one modulo 2^32, and the final one, which
// the verifier bounds (|bias| + fan_in 127 255 <= INT32_MAX, model.cpp),
// equals the reference's int32 accumulator exactly, in whatever order the
// terms were added.
//
// Convolution, one layer (stride 1, any padding):
//   1. pairs: the padded input as 32-bit words, word (c2, y, x) holding d of
//      channels 2 c2 (low half) and 2 c2 + 1 (high half) at (y, x); the
//      padding border and the channel past an odd in_channels hold 0 (real
//      0, d = 0, adds nothing, as the reference's skipped taps add
//      nothing). At most 33 KiB on the stack; larger layers use the
//      portable kernel.
//   2. For each group of four output channels, their weights as the same
//      pairs (w of channels 2 c2 and 2 c2 + 1 at one (ky, kx)).
//   3. For each block of output rows, int32 accumulators with the padded
//      input's row stride: two vectors of eight accumulators for each of
//      the four channels stay in registers over every tap (c2, ky, kx).
//   4. Requantisation of eight outputs at a time with the reference's
//      formula in 64-bit lanes: AVX2 has no 64-bit arithmetic shift, so
//      floor(x / 2^s) is taken as ((x + 2^63) >> s) - 2^(63 - s) with a
//      logical shift (exact: 2^s divides 2^63), then the clamp to
//      [-128, 127] by 64-bit comparisons.
// Dense layers: d of the inputs once, then per output sixteen 16-bit
// products per vpmaddwd against the row's weights widened to int16, the
// lanes summed at the end, and the reference's requantisation.
// Activation tables: sixteen vpshufb lookups of sixteen entries, blended.
#include <limits>

#include "rbd/network.h"
#include "reference.h"

#include "x86_intrinsics.h"

namespace rbd {
namespace kernels {

#if RBD_X86_INTRINSICS

RBD_X86_INTRINSICS_BEGIN  // x86_intrinsics.h says why
// NOLINTBEGIN(cppcoreguidelines-pro-type-reinterpret-cast)

// NOLINTNEXTLINE(cppcoreguidelines-macro-usage): an attribute, not a constant
#define RBD_AVX2_TARGET __attribute__((target("avx2")))

namespace {

constexpr std::uint32_t kLanes = 8;              // int32 lanes of one vector
constexpr std::uint32_t kGroup = 4;              // output channels per pass over the pairs
constexpr std::uint32_t kTileVectors = 2;        // vectors per channel held in registers (8 of the 16;
                                                 // 3 measured slower: the compiler spills)
constexpr std::uint32_t kMaxPairWords = 8192 + 64;  // the pairs of one layer and their slack: 33 KiB
constexpr std::uint32_t kGroupWords = 240;       // accumulators per output channel: 4 x 960 bytes
constexpr std::uint32_t kMaxWeightPairs = 576;   // pairs per output channel (c2 x K x K): 4 x 2.3 KiB
constexpr std::uint32_t kMaxDenseInputs = 1024;  // d of a dense layer's inputs: 2 KiB

bool available() noexcept {
  return kernel_choice() != KernelChoice::kPortable && (x86_cpu_features() & kX86Avx2) != 0u;
}

// AVX-VNNI's byte dot products instead of vpmaddwd, unless the choice asks
// for plain AVX2.
bool vnni_available() noexcept {
  const KernelChoice choice = kernel_choice();
  return (choice == KernelChoice::kAuto || choice == KernelChoice::kNoAvx512) &&
         (x86_cpu_features() & kX86AvxVnni) != 0u;
}

struct Padded {
  std::uint32_t height, width;  // of the padded input
  std::uint32_t groups;         // input channel pairs (AVX2) or quads (AVX-VNNI): the words per pixel
};

std::uint32_t pair_word(std::int32_t low, std::int32_t high) noexcept {
  return (static_cast<std::uint32_t>(low) & 0xFFFFu) | (static_cast<std::uint32_t>(high) << 16u);
}

// dst[x] = pair(lo[x] - zp, hi[x] - zp) for x < n (0 for the high halves
// when !has_high; hi is then not read), sixteen at a time.
RBD_AVX2_TARGET void pair_row(const std::int8_t* lo, const std::int8_t* hi, bool has_high, std::uint32_t n,
                              std::int32_t zp, std::uint32_t* dst) noexcept {
  const __m256i zp16 = _mm256_set1_epi16(static_cast<short>(zp));
  std::uint32_t x = 0;
  for (; x + 16u <= n; x += 16u) {
    const __m256i a = _mm256_sub_epi16(_mm256_cvtepi8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(lo + x))), zp16);
    const __m256i b = has_high ? _mm256_sub_epi16(_mm256_cvtepi8_epi16(_mm_loadu_si128(
                                                      reinterpret_cast<const __m128i*>(hi + x))),
                                                  zp16)
                               : _mm256_setzero_si256();
    // Interleaved per 128-bit half: pixels 0-3 | 8-11 and 4-7 | 12-15.
    const __m256i p0 = _mm256_unpacklo_epi16(a, b);
    const __m256i p1 = _mm256_unpackhi_epi16(a, b);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + x), _mm256_permute2x128_si256(p0, p1, 0x20));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + x + 8u), _mm256_permute2x128_si256(p0, p1, 0x31));
  }
  for (; x < n; ++x) {
    dst[x] = pair_word(static_cast<std::int32_t>(lo[x]) - zp, has_high ? static_cast<std::int32_t>(hi[x]) - zp : 0);
  }
}

// The padded input as channel pairs of d = v - zp (step 1 above).
RBD_AVX2_TARGET void build_pairs(const Conv2dGeometry& g, const Padded& pd, const std::int8_t* in,
                                 std::int32_t zp_in, std::uint32_t* pairs) noexcept {
  const std::uint32_t P = g.padding;
  const std::size_t plane = static_cast<std::size_t>(g.in_height) * g.in_width;
  for (std::uint32_t c2 = 0; c2 < pd.groups; ++c2) {
    const std::int8_t* lo = in + static_cast<std::size_t>(2u * c2) * plane;
    const bool has_high = 2u * c2 + 1u < g.in_channels;
    const std::int8_t* hi = has_high ? lo + plane : lo;
    for (std::uint32_t yp = 0; yp < pd.height; ++yp) {
      std::uint32_t* row = pairs + (static_cast<std::size_t>(c2) * pd.height + yp) * pd.width;
      if (yp < P || yp - P >= g.in_height) {
        for (std::uint32_t xp = 0; xp < pd.width; ++xp) {
          row[xp] = 0u;
        }
        continue;
      }
      for (std::uint32_t xp = 0; xp < P; ++xp) {
        row[xp] = 0u;
        row[P + g.in_width + xp] = 0u;
      }
      const std::size_t at = static_cast<std::size_t>(yp - P) * g.in_width;
      pair_row(lo + at, hi + at, has_high, g.in_width, zp_in, row + P);
    }
  }
}

// The weights of one output channel as pairs, in the order (c2, ky, kx):
// the channel's C K K weights widened to int16 (wide, zero-filled to the
// even channel count and 16 elements past it), then for each c2 the K K values of channel 2 c2 interleaved with
// those of channel 2 c2 + 1, sixteen taps at a time. A step past K K writes
// pairs of the next c2 (rewritten by its own step) or into wp's slack.
RBD_AVX2_TARGET void pack_weights(const Conv2dGeometry& g, std::uint32_t c2_count, const std::int8_t* w_o,
                                  std::int16_t* wide, std::uint32_t* wp) noexcept {
  const std::uint32_t KK = g.kernel * g.kernel;
  const std::uint32_t n = g.in_channels * KK;
  std::uint32_t i = 0;
  for (; i + 16u <= n; i += 16u) {
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(wide + i),
                        _mm256_cvtepi8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(w_o + i))));
  }
  const std::uint32_t end = 2u * c2_count * KK + 16u;  // <= 2 kMaxWeightPairs + 16
  for (; i < end; ++i) {
    wide[i] = i < n ? std::int16_t{w_o[i]} : std::int16_t{0};  // the odd channel's partner and the slack read as 0
  }
  for (std::uint32_t c2 = 0; c2 < c2_count; ++c2) {
    const std::int16_t* lo = wide + static_cast<std::size_t>(2u * c2) * KK;
    for (std::uint32_t t = 0; t < KK; t += 16u) {
      const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lo + t));
      const __m256i b = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(lo + KK + t));
      const __m256i p0 = _mm256_unpacklo_epi16(a, b);
      const __m256i p1 = _mm256_unpackhi_epi16(a, b);
      std::uint32_t* dst = wp + std::size_t{c2} * KK + t;
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst), _mm256_permute2x128_si256(p0, p1, 0x20));
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(dst + 8u), _mm256_permute2x128_si256(p0, p1, 0x31));
    }
  }
}

struct Requant {
  std::int32_t multiplier;
  std::uint32_t shift;
  std::int32_t zp_out;
};

// requantize() of the four int32 values in the low halves of the 64-bit
// lanes of a (sign-extended here), in 64-bit lanes.
RBD_AVX2_TARGET __m256i requantize_quads(__m256i a, const Requant& rq) noexcept {
  const __m256i product = _mm256_mul_epi32(a, _mm256_set1_epi64x(rq.multiplier));  // signed 32 x 32 -> 64
  const auto half = static_cast<std::int64_t>(std::uint64_t{1} << (rq.shift - 1u));  // shift in [1, 62]
  const __m256i sign = _mm256_set1_epi64x(std::numeric_limits<std::int64_t>::min());  // 2^63 as a bit pattern
  const __m128i count = _mm_cvtsi32_si128(static_cast<int>(rq.shift));
  // floor((product + half) / 2^shift) = ((. + 2^63) >> shift, logical) - 2^(63 - shift).
  const __m256i biased = _mm256_xor_si256(_mm256_add_epi64(product, _mm256_set1_epi64x(half)), sign);
  const __m256i rounded = _mm256_sub_epi64(_mm256_srl_epi64(biased, count),
                                           _mm256_srl_epi64(sign, count));
  __m256i q = _mm256_add_epi64(rounded, _mm256_set1_epi64x(rq.zp_out));
  const __m256i lo = _mm256_set1_epi64x(-128);
  const __m256i hi = _mm256_set1_epi64x(127);
  q = _mm256_blendv_epi8(q, lo, _mm256_cmpgt_epi64(lo, q));
  return _mm256_blendv_epi8(q, hi, _mm256_cmpgt_epi64(q, hi));
}

// out[x] = requantize(acc[x], ...) for x < n: eight at a time, the rest one by one.
// With shift >= 32 (the usual case: the factor M 2^-shift is below 1/2 and
// M >= 2^30), |product + half| < 2^62 makes floor(. / 2^shift) an int32:
// the high 32 bits of the 64-bit sum, floor(. / 2^32), shifted right by
// shift - 32 in 32-bit lanes; the saturating packs are then the clamp to
// [-128, 127]. Otherwise the value is formed and clamped in 64-bit lanes.
RBD_AVX2_TARGET void requantize_row(const std::int32_t* acc, std::uint32_t n, const Requant& rq,
                                    std::int8_t* out) noexcept {
  const __m256i multiplier = _mm256_set1_epi64x(rq.multiplier);
  const auto half_value = static_cast<std::int64_t>(std::uint64_t{1} << (rq.shift - 1u));  // shift in [1, 62]
  const __m256i half = _mm256_set1_epi64x(half_value);
  const __m128i count = _mm_cvtsi32_si128(static_cast<int>(rq.shift >= 32u ? rq.shift - 32u : 0u));
  const __m256i zp = _mm256_set1_epi32(rq.zp_out);
  const __m256i order = _mm256_setr_epi32(0, 4, 0, 4, 0, 4, 0, 4);
  std::uint32_t x = 0;
  for (; x + kLanes <= n; x += kLanes) {
    const __m256i a = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(acc + x));
    __m256i both;
    if (rq.shift >= 32u) {
      // High halves of the 64-bit sums: lanes 0, 2, 4, 6 moved down, lanes 1, 3, 5, 7 in place.
      const __m256i even = _mm256_add_epi64(_mm256_mul_epi32(a, multiplier), half);
      const __m256i odd = _mm256_add_epi64(_mm256_mul_epi32(_mm256_srli_epi64(a, 32), multiplier), half);
      const __m256i high = _mm256_blend_epi32(_mm256_srli_epi64(even, 32), odd, 0xAA);
      both = _mm256_add_epi32(_mm256_sra_epi32(high, count), zp);  // |.| < 2^30 + 128: no wrap
    } else {
      const __m256i even = requantize_quads(a, rq);                        // lanes 0, 2, 4, 6
      const __m256i odd = requantize_quads(_mm256_srli_epi64(a, 32), rq);  // lanes 1, 3, 5, 7
      // In [-128, 127]: the low 32 bits of each 64-bit result are the value.
      both = _mm256_blend_epi32(even, _mm256_slli_epi64(odd, 32), 0xAA);
    }
    const __m256i words = _mm256_packs_epi32(both, both);  // per 128-bit half: 4 values, twice
    const __m256i bytes = _mm256_packs_epi16(words, words);
    const __m256i gathered = _mm256_permutevar8x32_epi32(bytes, order);
    _mm_storel_epi64(reinterpret_cast<__m128i*>(out + x), _mm256_castsi256_si128(gathered));
  }
  for (; x < n; ++x) {
    // acc[x] was written by the tiles, which conv_group calls through pointers.
    out[x] = requantize(acc[x], rq.multiplier, rq.shift, rq.zp_out);  // NOLINT(clang-analyzer-core.CallAndMessage)
  }
}

struct GroupJob {
  std::uint32_t o, group;              // output channels o .. o + group - 1, group in [1, 4]
  const std::uint32_t* wp[kGroup];     // their weight pairs (zero pairs for missing channels)
  std::int32_t bias[kGroup];
};

// The parts of a tile's accumulation that the pairs' (AVX2) and the quads'
// (AVX-VNNI) versions share; inlined into both (AVX-VNNI code may inline
// AVX2 code, not the other way round, so the two tap loops stay apart).
template <std::uint32_t V>
RBD_AVX2_TARGET inline __attribute__((always_inline)) void tile_start(const GroupJob& job,
                                                                     __m256i (&a)[kGroup][V]) noexcept {
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    for (std::uint32_t v = 0; v < V; ++v) {
      a[j][v] = _mm256_set1_epi32(job.bias[j]);
    }
  }
}

template <std::uint32_t V>
RBD_AVX2_TARGET inline __attribute__((always_inline)) void tile_load(const std::uint32_t* s,
                                                                    __m256i (&u)[V]) noexcept {
  for (std::uint32_t v = 0; v < V; ++v) {
    u[v] = _mm256_loadu_si256(reinterpret_cast<const __m256i*>(s + std::size_t{kLanes} * v));
  }
}

template <std::uint32_t V>
RBD_AVX2_TARGET inline __attribute__((always_inline)) void tile_store(const __m256i (&a)[kGroup][V],
                                                                     std::int32_t* const acc[kGroup]) noexcept {
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    for (std::uint32_t v = 0; v < V; ++v) {
      _mm256_storeu_si256(reinterpret_cast<__m256i*>(acc[j] + std::size_t{kLanes} * v), a[j][v]);
    }
  }
}

// V vectors of accumulators for each of the four output channels, held in
// registers over all c2 x K x K taps, then stored to acc. offsets[t] is tap
// t's word offset in the pairs. Not inlined: conv_group calls it (and the
// quads' version, compiled for AVX-VNNI) through a pointer, once per tile.
template <std::uint32_t V>
RBD_AVX2_TARGET void accumulate_tile(const std::uint32_t* src, const std::uint32_t* offsets,
                                            std::uint32_t taps, const GroupJob& job,
                                            std::int32_t* const acc[kGroup]) noexcept {
  __m256i a[kGroup][V];
  tile_start<V>(job, a);
  for (std::uint32_t t = 0; t < taps; ++t) {
    const std::uint32_t* s = src + offsets[t];
    __m256i u[V];
    tile_load<V>(s, u);
    for (std::uint32_t j = 0; j < kGroup; ++j) {
      const __m256i wv = _mm256_set1_epi32(static_cast<int>(job.wp[j][t]));
      for (std::uint32_t v = 0; v < V; ++v) {
        a[j][v] = _mm256_add_epi32(a[j][v], _mm256_madd_epi16(u[v], wv));
      }
    }
  }
  tile_store<V>(a, acc);
}

// A tile's accumulation: the pairs' multiply (AVX2) or the quads' (AVX-VNNI),
// for kTileVectors vectors per channel or for one.
using TileFn = void (*)(const std::uint32_t* src, const std::uint32_t* offsets, std::uint32_t taps,
                        const GroupJob& job, std::int32_t* const acc[kGroup]) noexcept;
struct Tiles {
  TileFn wide, one;
};

struct Requantisation {
  const std::int32_t* multiplier;
  const std::uint8_t* shift;
  std::int32_t zp_out;
};

RBD_AVX2_TARGET void conv_group(const Conv2dGeometry& g, const Padded& pd, const std::uint32_t* words,
                                const std::uint32_t* offsets, const GroupJob& job, const Tiles& tiles,
                                const Requantisation& rq_all, std::int8_t* out) noexcept {
  alignas(32) std::int32_t acc[kGroup][kGroupWords];
  const std::uint32_t W = pd.width;
  const std::uint32_t taps = pd.groups * g.kernel * g.kernel;
  const std::uint32_t rows_per_block = kGroupWords / W;  // >= 1: checked by the caller
  for (std::uint32_t y0 = 0; y0 < g.out_height; y0 += rows_per_block) {
    const std::uint32_t rows = g.out_height - y0 < rows_per_block ? g.out_height - y0 : rows_per_block;
    const std::uint32_t n = (rows - 1u) * W + g.out_width;
    const std::uint32_t vectors = (n + kLanes - 1u) / kLanes;  // <= kGroupWords / kLanes
    const std::uint32_t* block = words + static_cast<std::size_t>(y0) * W;
    std::uint32_t v = 0;
    for (; v + kTileVectors <= vectors; v += kTileVectors) {
      std::int32_t* const tile_acc[kGroup] = {acc[0] + std::size_t{kLanes} * v, acc[1] + std::size_t{kLanes} * v,
                                              acc[2] + std::size_t{kLanes} * v, acc[3] + std::size_t{kLanes} * v};
      tiles.wide(block + std::size_t{kLanes} * v, offsets, taps, job, tile_acc);
    }
    for (; v < vectors; ++v) {
      std::int32_t* const tile_acc[kGroup] = {acc[0] + std::size_t{kLanes} * v, acc[1] + std::size_t{kLanes} * v,
                                              acc[2] + std::size_t{kLanes} * v, acc[3] + std::size_t{kLanes} * v};
      tiles.one(block + std::size_t{kLanes} * v, offsets, taps, job, tile_acc);
    }
    for (std::uint32_t j = 0; j < job.group; ++j) {
      const std::uint32_t o = job.o + j;
      const Requant rq{rq_all.multiplier[o], rq_all.shift[o], rq_all.zp_out};
      for (std::uint32_t r = 0; r < rows; ++r) {
        requantize_row(acc[j] + static_cast<std::size_t>(r) * W, g.out_width, rq,
                       out + (static_cast<std::size_t>(o) * g.out_height + y0 + r) * g.out_width);
      }
    }
  }
}

// The sum of the eight int32 lanes (exact: the callers' sums fit int32).
RBD_AVX2_TARGET std::int64_t sum_lanes(__m256i v) noexcept {
  alignas(32) std::int32_t lanes[kLanes];
  _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), v);
  std::int64_t sum = 0;
  for (const std::int32_t lane : lanes) {
    sum += lane;
  }
  return sum;
}

// One layer's prepared input and parameters.
struct Layer {
  const Conv2dGeometry& g;
  const Padded& pd;
  const std::uint32_t* words;    // pairs or quads of the padded input
  const std::uint32_t* offsets;  // word offset of each tap (group, ky, kx)
  const std::int8_t* w;
  const std::int32_t* b;
  std::int32_t zp_in;
  Requantisation rq;
};

// ---- AVX-VNNI: quads of bytes, four products per 32-bit lane ----
//
// vpdpbusd (VEX-encoded, AVX-VNNI) adds to each int32 lane the four products
// of four unsigned bytes by four signed bytes, as the AVX-512 kernel's
// (x86_avx512.cpp, which says why this is exact) does on 256-bit vectors:
// the input as u = v + 128, and the bracket b - (zp_in + 128) sum w as the
// accumulators' start. The padding border holds u = zp_in + 128 (real 0),
// the channels past in_channels 0 (their weights are 0).

// NOLINTNEXTLINE(cppcoreguidelines-macro-usage): an attribute, not a constant
#define RBD_AVXVNNI_TARGET __attribute__((target("avx2,avxvnni")))

// Quads of pixels x .. x + 7 (eight bytes of each row; rows past valid: 0).
RBD_AVX2_TARGET inline void quads8(const std::int8_t* const rows[4], std::uint32_t valid, std::uint32_t x,
                                   std::uint32_t* dst) noexcept {
  const __m128i sign = _mm_set1_epi8(static_cast<char>(0x80));
  __m128i r[4];
  for (std::uint32_t j = 0; j < 4u; ++j) {
    r[j] = j < valid ? _mm_xor_si128(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(rows[j] + x)), sign)
                     : _mm_setzero_si128();
  }
  const __m128i lo01 = _mm_unpacklo_epi8(r[0], r[1]);
  const __m128i lo23 = _mm_unpacklo_epi8(r[2], r[3]);
  _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + x), _mm_unpacklo_epi16(lo01, lo23));
  _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + x + 4u), _mm_unpackhi_epi16(lo01, lo23));
}

// dst[x] = the bytes u of rows[0..3] at x (rows[j] for j < valid, 0 past
// them) for x < n: sixteen pixels at a time, the rest by a last step of
// eight that ends at n (it rewrites some of the same words with the same
// values; no byte past a row is read), and rows under 8 pixels one by one.
RBD_AVX2_TARGET void quad_row(const std::int8_t* const rows[4], std::uint32_t valid, std::uint32_t n,
                              std::uint32_t* dst) noexcept {
  const __m128i sign = _mm_set1_epi8(static_cast<char>(0x80));
  std::uint32_t x = 0;
  for (; x + 16u <= n; x += 16u) {
    __m128i r[4];
    for (std::uint32_t j = 0; j < 4u; ++j) {
      r[j] = j < valid ? _mm_xor_si128(_mm_loadu_si128(reinterpret_cast<const __m128i*>(rows[j] + x)), sign)
                       : _mm_setzero_si128();
    }
    const __m128i lo01 = _mm_unpacklo_epi8(r[0], r[1]);
    const __m128i hi01 = _mm_unpackhi_epi8(r[0], r[1]);
    const __m128i lo23 = _mm_unpacklo_epi8(r[2], r[3]);
    const __m128i hi23 = _mm_unpackhi_epi8(r[2], r[3]);
    _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + x), _mm_unpacklo_epi16(lo01, lo23));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + x + 4u), _mm_unpackhi_epi16(lo01, lo23));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + x + 8u), _mm_unpacklo_epi16(hi01, hi23));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + x + 12u), _mm_unpackhi_epi16(hi01, hi23));
  }
  if (n >= 8u) {
    for (; x + 8u <= n; x += 8u) {
      quads8(rows, valid, x, dst);
    }
    if (x < n) {
      quads8(rows, valid, n - 8u, dst);
    }
    return;
  }
  for (; x < n; ++x) {
    std::uint32_t word = 0;
    for (std::uint32_t j = 0; j < valid; ++j) {
      word |= static_cast<std::uint32_t>(static_cast<std::uint8_t>(rows[j][x]) ^ 0x80u) << (8u * j);
    }
    dst[x] = word;
  }
}

// The weights of one output channel as quads (c4, ky, kx), and the bracket
// b - (zp_in + 128) sum w (fits int32: x86_avx512.cpp says why). The C K K
// weights are copied to bytes (zero-filled to a multiple of four channels
// and 16 past it), then four channel rows are interleaved sixteen taps at a
// time; a step past K K writes quads of the next c4 (rewritten by its own
// step) or into wq's slack of 16 words.
RBD_AVX2_TARGET std::int32_t pack_quads(const Conv2dGeometry& g, std::uint32_t c4_count, const std::int8_t* w_o,
                                        std::int32_t bias, std::int32_t zp_in, std::int8_t* bytes,
                                        std::uint32_t* wq) noexcept {
  const std::uint32_t KK = g.kernel * g.kernel;
  const std::uint32_t n = g.in_channels * KK;
  const std::uint32_t end = 4u * c4_count * KK + 16u;  // <= 4 kMaxWeightPairs + 16
  std::int32_t sum = 0;  // |sum| <= 127 fan_in
  for (std::uint32_t i = 0; i < end; ++i) {
    const std::int8_t wv = i < n ? w_o[i] : std::int8_t{0};
    bytes[i] = wv;
    sum += wv;
  }
  for (std::uint32_t c4 = 0; c4 < c4_count; ++c4) {
    const std::int8_t* rows = bytes + static_cast<std::size_t>(4u * c4) * KK;
    for (std::uint32_t t = 0; t < KK; t += 16u) {
      __m128i r[4];
      for (std::uint32_t j = 0; j < 4u; ++j) {
        r[j] = _mm_loadu_si128(reinterpret_cast<const __m128i*>(rows + std::size_t{j} * KK + t));
      }
      const __m128i lo01 = _mm_unpacklo_epi8(r[0], r[1]);
      const __m128i hi01 = _mm_unpackhi_epi8(r[0], r[1]);
      const __m128i lo23 = _mm_unpacklo_epi8(r[2], r[3]);
      const __m128i hi23 = _mm_unpackhi_epi8(r[2], r[3]);
      std::uint32_t* dst = wq + std::size_t{c4} * KK + t;
      _mm_storeu_si128(reinterpret_cast<__m128i*>(dst), _mm_unpacklo_epi16(lo01, lo23));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + 4u), _mm_unpackhi_epi16(lo01, lo23));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + 8u), _mm_unpacklo_epi16(hi01, hi23));
      _mm_storeu_si128(reinterpret_cast<__m128i*>(dst + 12u), _mm_unpackhi_epi16(hi01, hi23));
    }
  }
  return static_cast<std::int32_t>(bias - static_cast<std::int64_t>(zp_in + 128) * sum);
}

template <std::uint32_t V>
RBD_AVXVNNI_TARGET void accumulate_quads(const std::uint32_t* src, const std::uint32_t* offsets, std::uint32_t taps,
                                         const GroupJob& job, std::int32_t* const acc[kGroup]) noexcept {
  __m256i a[kGroup][V];
  tile_start<V>(job, a);
  for (std::uint32_t t = 0; t < taps; ++t) {
    const std::uint32_t* s = src + offsets[t];
    __m256i u[V];
    tile_load<V>(s, u);
    for (std::uint32_t j = 0; j < kGroup; ++j) {
      const __m256i wv = _mm256_set1_epi32(static_cast<int>(job.wp[j][t]));
      for (std::uint32_t v = 0; v < V; ++v) {
        a[j][v] = _mm256_dpbusd_avx_epi32(a[j][v], u[v], wv);
      }
    }
  }
  tile_store<V>(a, acc);
}

// Groups of four output channels (step 2): their weights as pairs and their
// biases, or as quads and their brackets; then conv_group.
RBD_AVX2_TARGET void conv_groups(const Layer& L, bool quads, std::int8_t* out) noexcept {
  const std::uint32_t KK = L.g.kernel * L.g.kernel;
  alignas(32) std::uint32_t packed[kGroup][kMaxWeightPairs + 16u];
  alignas(32) std::int16_t wide[2u * kMaxWeightPairs + 16u];  // the pairs' scratch
  alignas(32) std::int8_t bytes[4u * kMaxWeightPairs + 32u];  // the quads'
  const std::size_t weights_per_channel = static_cast<std::size_t>(L.g.in_channels) * KK;
  const Tiles tiles = quads ? Tiles{&accumulate_quads<kTileVectors>, &accumulate_quads<1>}
                            : Tiles{&accumulate_tile<kTileVectors>, &accumulate_tile<1>};
  for (std::uint32_t o = 0; o < L.g.out_channels; o += kGroup) {
    GroupJob job{};
    job.o = o;
    job.group = L.g.out_channels - o < kGroup ? L.g.out_channels - o : kGroup;
    for (std::uint32_t j = 0; j < kGroup; ++j) {
      if (j >= job.group) {
        for (std::uint32_t t = 0; t < L.pd.groups * KK; ++t) {
          packed[j][t] = 0u;
        }
        job.bias[j] = 0;
      } else if (quads) {
        job.bias[j] = pack_quads(L.g, L.pd.groups, L.w + (o + j) * weights_per_channel, L.b[o + j], L.zp_in,
                                 bytes, packed[j]);
      } else {
        pack_weights(L.g, L.pd.groups, L.w + (o + j) * weights_per_channel, wide, packed[j]);
        job.bias[j] = L.b[o + j];
      }
      job.wp[j] = packed[j];
    }
    conv_group(L.g, L.pd, L.words, L.offsets, job, tiles, L.rq, out);
  }
}

}  // namespace

// The padded input as channel quads of u (zp_in + 128 in the border), for
// this file's kernel and the AVX-512 one (reference.h).
RBD_AVX2_TARGET void build_input_quads(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in,
                                       std::uint32_t* quads) noexcept {
  const std::uint32_t P = g.padding;
  const Padded pd{g.in_height + 2u * P, g.in_width + 2u * P, (g.in_channels + 3u) / 4u};
  const std::size_t plane = static_cast<std::size_t>(g.in_height) * g.in_width;
  const auto pad_byte = static_cast<std::uint32_t>(static_cast<std::uint8_t>(zp_in + 128));
  for (std::uint32_t c4 = 0; c4 < pd.groups; ++c4) {
    const std::uint32_t valid = g.in_channels - 4u * c4 < 4u ? g.in_channels - 4u * c4 : 4u;
    std::uint32_t pad_word = 0;
    for (std::uint32_t j = 0; j < valid; ++j) {
      pad_word |= pad_byte << (8u * j);
    }
    for (std::uint32_t yp = 0; yp < pd.height; ++yp) {
      std::uint32_t* row = quads + (static_cast<std::size_t>(c4) * pd.height + yp) * pd.width;
      if (yp < P || yp - P >= g.in_height) {
        for (std::uint32_t xp = 0; xp < pd.width; ++xp) {
          row[xp] = pad_word;
        }
        continue;
      }
      for (std::uint32_t xp = 0; xp < P; ++xp) {
        row[xp] = pad_word;
        row[P + g.in_width + xp] = pad_word;
      }
      const std::int8_t* rows[4];
      for (std::uint32_t j = 0; j < 4u; ++j) {
        rows[j] = in + (4u * c4 + (j < valid ? j : 0u)) * plane + static_cast<std::size_t>(yp - P) * g.in_width;
      }
      quad_row(rows, valid, g.in_width, row + P);
    }
  }
}

RBD_AVX2_TARGET bool conv2d_i8_avx2(const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in,
                                    const std::int8_t* w, const std::int32_t* b, const std::int32_t* multiplier,
                                    const std::uint8_t* shift, std::int32_t zp_out, std::int8_t* out) noexcept {
  if (!available() || g.stride != 1u || g.kernel == 0u) {
    return false;
  }
  const bool quads = vnni_available();
  const std::uint32_t per_word = quads ? 4u : 2u;
  const Padded pd{g.in_height + 2u * g.padding, g.in_width + 2u * g.padding,
                  (g.in_channels + per_word - 1u) / per_word};
  const std::uint32_t KK = g.kernel * g.kernel;
  // The accumulators of a block's last vector may reach past its outputs by
  // up to 7 words, and the tile reads (K - 1) rows and columns further: the
  // words buffer has that slack (zeros), so every read is inside it.
  const std::uint64_t count = std::uint64_t{pd.groups} * pd.height * pd.width;
  constexpr std::uint64_t kSlack = std::uint64_t{kLanes} * kTileVectors;
  if (pd.width > kGroupWords || count + kSlack > kMaxPairWords ||
      std::uint64_t{pd.groups} * KK > kMaxWeightPairs) {
    return false;
  }
  alignas(32) std::uint32_t words[kMaxPairWords];
  if (quads) {
    build_input_quads(g, in, zp_in, words);
  } else {
    build_pairs(g, pd, in, zp_in, words);
  }
  for (std::uint64_t i = count; i < count + kSlack; ++i) {
    words[i] = 0u;
  }
  std::uint32_t offsets[kMaxWeightPairs];
  for (std::uint32_t c = 0; c < pd.groups; ++c) {
    for (std::uint32_t ky = 0; ky < g.kernel; ++ky) {
      for (std::uint32_t kx = 0; kx < g.kernel; ++kx) {
        offsets[(c * g.kernel + ky) * g.kernel + kx] = (c * pd.height + ky) * pd.width + kx;
      }
    }
  }
  const Layer layer{g, pd, words, offsets, w, b, zp_in, Requantisation{multiplier, shift, zp_out}};
  conv_groups(layer, quads, out);
  return true;
}

RBD_AVX2_TARGET bool dense_i8_avx2(std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                                   const std::int8_t* w, const std::int32_t* b, const std::int32_t* multiplier,
                                   const std::uint8_t* shift, std::int32_t zp_out, std::int8_t* out) noexcept {
  if (!available() || n_in > kMaxDenseInputs) {
    return false;
  }
  alignas(32) std::int16_t d[kMaxDenseInputs];
  for (std::uint32_t i = 0; i < n_in; ++i) {
    d[i] = static_cast<std::int16_t>(static_cast<std::int32_t>(in[i]) - zp_in);  // in [-255, 255]
  }
  const std::uint32_t full = n_in - n_in % 16u;
  for (std::uint32_t o = 0; o < n_out; ++o) {
    const std::int8_t* row = w + static_cast<std::size_t>(o) * n_in;
    __m256i sum = _mm256_setzero_si256();
    for (std::uint32_t i = 0; i < full; i += 16u) {
      const __m256i wv = _mm256_cvtepi8_epi16(_mm_loadu_si128(reinterpret_cast<const __m128i*>(row + i)));
      const __m256i dv = _mm256_load_si256(reinterpret_cast<const __m256i*>(d + i));
      sum = _mm256_add_epi32(sum, _mm256_madd_epi16(wv, dv));
    }
    std::int64_t acc = std::int64_t{b[o]} + sum_lanes(sum);  // both parts of the exact int32 sum
    for (std::uint32_t i = full; i < n_in; ++i) {
      acc += std::int64_t{row[i]} * d[i];
    }
    out[o] = requantize(static_cast<std::int32_t>(acc), multiplier[o], shift[o], zp_out);
  }
  return true;
}

RBD_AVX2_TARGET bool lookup_i8_avx2(std::uint32_t n, const std::int8_t* table, std::int8_t* x) noexcept {
  if (!available()) {
    return false;
  }
  // table[v + 128] = table[u] with u = v ^ 0x80 as a byte: for each of the
  // sixteen rows of sixteen entries, vpshufb looks up u's low four bits,
  // and the lanes whose high four bits are that row's number take it.
  __m256i rows[16];
  for (std::uint32_t r = 0; r < 16u; ++r) {
    rows[r] = _mm256_broadcastsi128_si256(_mm_loadu_si128(reinterpret_cast<const __m128i*>(table + std::size_t{16} * r)));
  }
  const __m256i sign = _mm256_set1_epi8(static_cast<char>(0x80));
  const __m256i nibble = _mm256_set1_epi8(0x0F);
  std::uint32_t i = 0;
  for (; i + 32u <= n; i += 32u) {
    const __m256i u = _mm256_xor_si256(_mm256_loadu_si256(reinterpret_cast<const __m256i*>(x + i)), sign);
    const __m256i low = _mm256_and_si256(u, nibble);
    const __m256i high = _mm256_and_si256(_mm256_srli_epi16(u, 4), nibble);
    __m256i result = _mm256_setzero_si256();
    for (std::uint32_t r = 0; r < 16u; ++r) {
      const __m256i mine = _mm256_cmpeq_epi8(high, _mm256_set1_epi8(static_cast<char>(r)));
      result = _mm256_blendv_epi8(result, _mm256_shuffle_epi8(rows[r], low), mine);
    }
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(x + i), result);
  }
  for (; i < n; ++i) {
    x[i] = table[static_cast<std::int32_t>(x[i]) + 128];
  }
  return true;
}

// NOLINTEND(cppcoreguidelines-pro-type-reinterpret-cast)
RBD_X86_INTRINSICS_END

#else

bool lookup_i8_avx2(std::uint32_t, const std::int8_t*, std::int8_t*) noexcept { return false; }

bool conv2d_i8_avx2(const Conv2dGeometry&, const std::int8_t*, std::int32_t, const std::int8_t*, const std::int32_t*,
                    const std::int32_t*, const std::uint8_t*, std::int32_t, std::int8_t*) noexcept {
  return false;
}
bool dense_i8_avx2(std::uint32_t, std::uint32_t, const std::int8_t*, std::int32_t, const std::int8_t*,
                   const std::int32_t*, const std::int32_t*, const std::uint8_t*, std::int32_t,
                   std::int8_t*) noexcept {
  return false;
}

#endif

}  // namespace kernels
}  // namespace rbd
