// float32 kernels with x86-64 AVX-512F, bit-identical to the reference
// kernels (reference_f32.cpp). Built on every target; on anything but
// x86-64, on CPUs without AVX-512F (x86_cpu.cpp) and under any kernel choice
// but kAuto, every function here returns false and the portable kernels run.
//
// Why each is exact. The vectors hold different outputs, never parts of one
// output's sum: every output is still formed by the reference's sequence of
// IEEE operations, one rounding per product and per addition (the products
// are _mm512_mul_ps, the sums _mm512_add_ps: the runtime is built with
// -ffp-contract=off, so nothing is fused into a multiply-add).
//
// Convolution (stride 1, kernel up to 5 x 5, any padding). Outputs are
// numbered q = y S + x with S = in_width + 2 padding, the padded input's
// row width: for every tap (c, ky, kx), the inputs of 16 consecutive q are
// 16 consecutive floats of the padded plane, at q + ky S + kx. The columns
// x >= out_width are computed in no lane that is stored. A tile is 64
// consecutive q: the padded input rows it reads are copied, all channels,
// into a stack buffer (zeros in the border), and for every tap a 16-bit
// mask per vector says which lanes the reference computes: the lanes whose
// tap lies inside the image and whose output exists. The loads are masked
// (no other lane is read) and so are the additions: a lane whose tap the
// reference skips keeps its accumulator, so a sum that is -0 stays -0 (adding
// w * 0 would make it +0). For each group of four output channels, the
// 4 x 4 vectors of accumulators stay in registers over all (c, ky, kx) in
// the reference's order, starting from the bias.
//
// Dense: sixteen outputs per vector, acc + w * x from the bias in the order
// of i; the weights w[o][i] of sixteen rows are read sixteen columns at a
// time and transposed in registers, so that each vector holds one column.
//
// ELU: x > 0 ? x : alpha (exp(x) - 1) with detmath::exp's own operations
// (its range tests, round_to_int as truncation and the half-way correction,
// the same Horner polynomial, 2^k from exponent bits) on sixteen lanes, less
// the tests that cannot apply where exp is used, x <= 0.
#include "rbd/network.h"
#include "reference.h"

#include "x86_intrinsics.h"

namespace rbd {
namespace kernels {

#if RBD_X86_INTRINSICS

RBD_X86_INTRINSICS_BEGIN  // x86_intrinsics.h says why
#if !defined(__clang__)
// GCC 12's conversion intrinsics start from _mm512_undefined_ps(), which it
// then reports as (maybe) uninitialised.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#pragma GCC diagnostic ignored "-Wuninitialized"
#endif

// NOLINTNEXTLINE(cppcoreguidelines-macro-usage): an attribute, not a constant
#define RBD_AVX512F_TARGET __attribute__((target("avx2,avx512f")))

namespace {

constexpr std::uint32_t kLanes = 16;
constexpr std::uint32_t kVectors = 6;                  // vectors of outputs per tile, at most
constexpr std::uint32_t kTile = kLanes * kVectors;     // outputs q per tile, at most
constexpr std::uint32_t kGroup = 4;                    // output channels per pass over a tile
constexpr std::uint32_t kMaxKernel = 5;
constexpr std::uint32_t kMaxTaps = kMaxKernel * kMaxKernel;
constexpr std::uint32_t kMaxRowWidth = 128;            // S, the padded input's width
constexpr std::uint32_t kRowWords = 6144;              // a tile's padded input rows, all channels
constexpr std::uint32_t kSlackWords = kTile + (kMaxKernel + 1u) * kMaxRowWidth;  // reads past them
// Stack: 27 KiB of rows, 150 masks, 1.5 KiB of tile sums.

bool available() noexcept {
  return kernel_choice() == KernelChoice::kAuto && (x86_cpu_features() & kX86Avx512F) != 0u;
}

__mmask16 first_lanes(std::uint32_t n) noexcept {  // the first min(n, 16) lanes
  return n >= kLanes ? static_cast<__mmask16>(0xFFFFu) : static_cast<__mmask16>((1u << n) - 1u);
}

std::uint32_t rows_spanned(std::uint32_t S) noexcept { return (kTile + S - 1u) / S + 1u; }

struct Tile {
  std::uint32_t q0;                   // first output q
  std::uint32_t lanes;                // outputs q per tile: 16 x (4, 5 or 6)
  std::uint32_t row0;                 // the output row of q0 = the first padded input row read
  const float* src;                   // padded input row row0 of channel 0, q0's column
  std::size_t channel_stride;         // of src
  std::uint32_t offset[kMaxTaps];     // tap (ky, kx) at src + ky S + kx
  __mmask16 mask[kMaxTaps][kVectors]; // lanes that compute the tap (padded layers)
};

// Sets the lane's bit in the masks of the taps (ky, kx) of output (y, x)
// that lie inside the image.
void mark_lane(const Conv2dGeometry& g, std::uint32_t y, std::uint32_t x, std::uint32_t lane, Tile& t) noexcept {
  const std::uint32_t K = g.kernel;
  const std::uint32_t P = g.padding;
  const auto bit = static_cast<__mmask16>(1u << (lane % kLanes));
  for (std::uint32_t ky = 0; ky < K; ++ky) {
    const bool row_inside = y + ky >= P && y + ky - P < g.in_height;
    for (std::uint32_t kx = 0; row_inside && kx < K; ++kx) {
      if (x + kx >= P && x + kx - P < g.in_width) {
        __mmask16& m = t.mask[ky * K + kx][lane / kLanes];
        m = static_cast<__mmask16>(m | bit);
      }
    }
  }
}

// Which lanes compute tap (ky, kx): output inside the plane, and the tap
// inside the image (the reference's tests on iy and ix).
void build_masks(const Conv2dGeometry& g, std::uint32_t S, Tile& t) noexcept {
  const std::uint32_t K = g.kernel;
  for (std::uint32_t tap = 0; tap < K * K; ++tap) {
    for (std::uint32_t v = 0; v < kVectors; ++v) {
      t.mask[tap][v] = 0;
    }
  }
  std::uint32_t y = t.q0 / S;
  std::uint32_t x = t.q0 % S;
  for (std::uint32_t lane = 0; lane < t.lanes; ++lane) {
    if (y < g.out_height && x < g.out_width) {
      mark_lane(g, y, x, lane, t);
    }
    x = x + 1u == S ? 0u : x + 1u;
    y = x == 0u ? y + 1u : y;
  }
}

// dst[i] = src[i] for i < n, sixteen at a time (masked: nothing past n is touched).
RBD_AVX512F_TARGET void copy_floats(const float* src, std::uint32_t n, float* dst) noexcept {
  for (std::uint32_t i = 0; i < n; i += kLanes) {
    const __mmask16 m = first_lanes(n - i);
    _mm512_mask_storeu_ps(dst + i, m, _mm512_maskz_loadu_ps(m, src + i));
  }
}

// Padded rows row0 .. row0 + count - 1 of every channel, zeros in the border.
RBD_AVX512F_TARGET void copy_rows(const Conv2dGeometry& g, std::uint32_t S, std::uint32_t row0, std::uint32_t count,
                                  const float* in, float* rows) noexcept {
  const std::uint32_t P = g.padding;
  for (std::uint32_t c = 0; c < g.in_channels; ++c) {
    const float* plane = in + static_cast<std::size_t>(c) * g.in_height * g.in_width;
    for (std::uint32_t r = 0; r < count; ++r) {
      float* dst = rows + (static_cast<std::size_t>(c) * count + r) * S;
      const std::uint32_t padded_row = row0 + r;
      for (std::uint32_t x = 0; x < S; x += kLanes) {
        _mm512_mask_storeu_ps(dst + x, first_lanes(S - x), _mm512_setzero_ps());
      }
      if (padded_row >= P && padded_row - P < g.in_height) {
        copy_floats(plane + static_cast<std::size_t>(padded_row - P) * g.in_width, g.in_width, dst + P);
      }
    }
  }
}

struct Group {
  const float* w[kGroup];  // the group's weights (a missing channel repeats the last one; not stored)
  float bias[kGroup];
};

// One tap for the 4 x V accumulators: a[j][v] += w_j * x[v], lanes masked
// (kMasked) or all.
template <bool kMasked, std::uint32_t V>
RBD_AVX512F_TARGET inline __attribute__((always_inline)) void add_tap(const float* s, const __mmask16* mask,
                                                                     const Group& grp, std::size_t k,
                                                                     __m512 (&a)[kGroup][V]) noexcept {
  __m512 x[V];
  for (std::uint32_t v = 0; v < V; ++v) {
    x[v] = kMasked ? _mm512_maskz_loadu_ps(mask[v], s + std::size_t{kLanes} * v)
                   : _mm512_loadu_ps(s + std::size_t{kLanes} * v);
  }
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    const __m512 wv = _mm512_set1_ps(grp.w[j][k]);
    for (std::uint32_t v = 0; v < V; ++v) {
      a[j][v] = kMasked ? _mm512_mask_add_ps(a[j][v], mask[v], a[j][v], _mm512_mul_ps(wv, x[v]))
                        : _mm512_add_ps(a[j][v], _mm512_mul_ps(wv, x[v]));
    }
  }
}

// The 4 x V accumulators of one group over one tile, kept in registers over
// every tap (c, ky, kx) in the reference's order, then stored to sums[j].
// Masked: padded layers (a skipped tap keeps the lane's sum). Unmasked: an
// unpadded layer, where every lane that is stored computes every tap, and
// the other lanes read inside the input or the slack past the copied rows.
template <bool kMasked, std::uint32_t V>
RBD_AVX512F_TARGET void accumulate(const Conv2dGeometry& g, const Tile& t, const Group& grp,
                                   float (&sums)[kGroup][kTile]) noexcept {
  const std::uint32_t KK = g.kernel * g.kernel;
  __m512 a[kGroup][V];
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    for (std::uint32_t v = 0; v < V; ++v) {
      a[j][v] = _mm512_set1_ps(grp.bias[j]);
    }
  }
  for (std::uint32_t c = 0; c < g.in_channels; ++c) {
    const float* base = t.src + t.channel_stride * c;
    const std::size_t wc = static_cast<std::size_t>(c) * KK;
    for (std::uint32_t tap = 0; tap < KK; ++tap) {
      add_tap<kMasked, V>(base + t.offset[tap], t.mask[tap], grp, wc + tap, a);
    }
  }
  for (std::uint32_t j = 0; j < kGroup; ++j) {
    for (std::uint32_t v = 0; v < V; ++v) {
      _mm512_store_ps(sums[j] + static_cast<std::size_t>(kLanes) * v, a[j][v]);
    }
  }
}

// The tile's outputs of channel o: the lanes with x < out_width, row by row.
RBD_AVX512F_TARGET void store_outputs(const Conv2dGeometry& g, std::uint32_t S, const Tile& t, std::uint32_t o,
                                      const float* tile, float* out) noexcept {
  std::uint32_t lane = 0;
  std::uint32_t y = t.row0;
  std::uint32_t x = t.q0 - t.row0 * S;
  while (lane < t.lanes && y < g.out_height) {
    const std::uint32_t run_end = x < g.out_width ? g.out_width : S;  // this row's outputs, or its unused columns
    const std::uint32_t n = run_end - x < t.lanes - lane ? run_end - x : t.lanes - lane;
    if (x < g.out_width) {
      float* dst = out + (static_cast<std::size_t>(o) * g.out_height + y) * g.out_width + x;
      copy_floats(tile + lane, n, dst);
    }
    lane += n;
    x += n;
    if (x == S) {
      x = 0;
      ++y;
    }
  }
}

RBD_AVX512F_TARGET void accumulate_any(const Conv2dGeometry& g, const Tile& t, const Group& grp,
                                       float (&sums)[kGroup][kTile]) noexcept {
  const bool masked = g.padding != 0u;
  if (t.lanes == 4u * kLanes) {
    masked ? accumulate<true, 4>(g, t, grp, sums) : accumulate<false, 4>(g, t, grp, sums);
  } else if (t.lanes == 5u * kLanes) {
    masked ? accumulate<true, 5>(g, t, grp, sums) : accumulate<false, 5>(g, t, grp, sums);
  } else {
    masked ? accumulate<true, 6>(g, t, grp, sums) : accumulate<false, 6>(g, t, grp, sums);
  }
}

// The tile size, 64, 80 or 96 outputs q, with the fewest lanes computed
// over the plane (ties: the larger tile).
std::uint32_t tile_lanes(std::uint32_t total) noexcept {
  std::uint32_t best = 6u * kLanes;
  std::uint32_t best_cost = (total + best - 1u) / best * best;
  for (std::uint32_t v = 5u; v >= 4u; --v) {
    const std::uint32_t lanes = v * kLanes;
    const std::uint32_t cost = (total + lanes - 1u) / lanes * lanes;
    if (cost < best_cost) {
      best = lanes;
      best_cost = cost;
    }
  }
  return best;
}

RBD_AVX512F_TARGET void conv_tile(const Conv2dGeometry& g, std::uint32_t S, const Tile& t, const float* w,
                                  const float* b, float* out) noexcept {
  const std::size_t weights_per_channel = static_cast<std::size_t>(g.in_channels) * g.kernel * g.kernel;
  alignas(64) float sums[kGroup][kTile];
  for (std::uint32_t o = 0; o < g.out_channels; o += kGroup) {
    Group grp{};
    for (std::uint32_t j = 0; j < kGroup; ++j) {
      const std::uint32_t oj = o + j < g.out_channels ? o + j : g.out_channels - 1u;
      grp.w[j] = w + oj * weights_per_channel;
      grp.bias[j] = b[oj];
    }
    accumulate_any(g, t, grp, sums);
    for (std::uint32_t j = 0; j < kGroup && o + j < g.out_channels; ++j) {
      store_outputs(g, S, t, o + j, sums[j], out);
    }
  }
}

// exp(x) by detmath::exp's operations, for the lanes with x <= 0 or NaN
// (the only ones ELU uses; the others are unspecified). There t = x log2(e)
// lies in [-126, 0] or the lane is NaN or below the underflow bound, so
// detmath::exp's overflow test, its rounding up (a fraction of t - trunc(t)
// >= 1/2) and its 2^k bound (k > 127) never apply, and are left out.
RBD_AVX512F_TARGET inline __attribute__((always_inline)) __m512 exp_nonpositive_lanes(__m512 x) noexcept {
  const __mmask16 nan = _mm512_cmp_ps_mask(x, x, _CMP_UNORD_Q);
  const __mmask16 under = _mm512_cmp_ps_mask(x, _mm512_set1_ps(-87.33654f), _CMP_LT_OQ);
  const __m512 t = _mm512_mul_ps(x, _mm512_set1_ps(1.442695041e+00f));
  // round_to_int: truncation, then -1 for a fraction <= -1/2.
  const __m512i truncated = _mm512_cvttps_epi32(t);
  const __m512 frac = _mm512_sub_ps(t, _mm512_cvtepi32_ps(truncated));
  const __mmask16 down = _mm512_cmp_ps_mask(frac, _mm512_set1_ps(-0.5f), _CMP_LE_OQ);
  const __m512i k = _mm512_mask_sub_epi32(truncated, down, truncated, _mm512_set1_epi32(1));
  const __m512 kf = _mm512_cvtepi32_ps(k);
  const __m512 r = _mm512_sub_ps(_mm512_sub_ps(x, _mm512_mul_ps(kf, _mm512_set1_ps(6.93359375e-01f))),
                                 _mm512_mul_ps(kf, _mm512_set1_ps(-2.121944400e-04f)));
  const float coefficients[7] = {1.388888889e-03f, 8.333333333e-03f, 4.166666667e-02f, 1.666666667e-01f,
                                 0.5f,             1.0f,             1.0f};
  __m512 p = _mm512_set1_ps(1.984126984e-04f);
  for (const float coefficient : coefficients) {
    p = _mm512_add_ps(_mm512_mul_ps(p, r), _mm512_set1_ps(coefficient));
  }
  const __m512 scale = _mm512_castsi512_ps(_mm512_slli_epi32(_mm512_add_epi32(k, _mm512_set1_epi32(127)), 23));
  p = _mm512_mul_ps(p, scale);
  p = _mm512_mask_mov_ps(p, under, _mm512_setzero_ps());
  return _mm512_mask_mov_ps(p, nan, x);
}

// column[k] = the weights w[r][k] of the block's rows r < rows (lanes
// past them 0), for the block's columns k < cols (16 rows of at most 16
// floats, row stride `stride`): a 16 x 16 transposition in registers.
RBD_AVX512F_TARGET void load_transposed(const float* block, std::uint32_t stride, std::uint32_t rows,
                                        std::uint32_t cols, __m512 (&column)[kLanes]) noexcept {
  const __mmask16 m = first_lanes(cols);
  __m512 t[kLanes];
  for (std::uint32_t r = 0; r < kLanes; r += 2u) {
    const __m512 a = r < rows ? _mm512_maskz_loadu_ps(m, block + static_cast<std::size_t>(r) * stride)
                              : _mm512_setzero_ps();
    const __m512 c = r + 1u < rows ? _mm512_maskz_loadu_ps(m, block + static_cast<std::size_t>(r + 1u) * stride)
                                   : _mm512_setzero_ps();
    t[r] = _mm512_unpacklo_ps(a, c);       // per 128-bit lane L: a[4L] c[4L] a[4L+1] c[4L+1]
    t[r + 1u] = _mm512_unpackhi_ps(a, c);  // a[4L+2] c[4L+2] a[4L+3] c[4L+3]
  }
  __m512 u[kLanes];  // u[4k + m], lane L: rows 4k .. 4k+3 at column 4L + m
  for (std::uint32_t k = 0; k < 4u; ++k) {
    const std::size_t q = std::size_t{4} * k;
    const __m512d lo = _mm512_castps_pd(t[q]);
    const __m512d hi = _mm512_castps_pd(t[q + 2u]);
    const __m512d lo1 = _mm512_castps_pd(t[q + 1u]);
    const __m512d hi1 = _mm512_castps_pd(t[q + 3u]);
    u[q] = _mm512_castpd_ps(_mm512_unpacklo_pd(lo, hi));
    u[q + 1u] = _mm512_castpd_ps(_mm512_unpackhi_pd(lo, hi));
    u[q + 2u] = _mm512_castpd_ps(_mm512_unpacklo_pd(lo1, hi1));
    u[q + 3u] = _mm512_castpd_ps(_mm512_unpackhi_pd(lo1, hi1));
  }
  for (std::uint32_t m4 = 0; m4 < 4u; ++m4) {  // columns 4L + m4
    const __m512 p0 = _mm512_shuffle_f32x4(u[m4], u[4u + m4], 0x44);       // u[m].0 u[m].1 u[4+m].0 u[4+m].1
    const __m512 q0 = _mm512_shuffle_f32x4(u[m4], u[4u + m4], 0xEE);       // lanes 2 and 3
    const __m512 p1 = _mm512_shuffle_f32x4(u[8u + m4], u[12u + m4], 0x44);
    const __m512 q1 = _mm512_shuffle_f32x4(u[8u + m4], u[12u + m4], 0xEE);
    column[m4] = _mm512_shuffle_f32x4(p0, p1, 0x88);        // lane 0 of the four: column m4
    column[4u + m4] = _mm512_shuffle_f32x4(p0, p1, 0xDD);   // lane 1: column 4 + m4
    column[8u + m4] = _mm512_shuffle_f32x4(q0, q1, 0x88);   // lane 2
    column[12u + m4] = _mm512_shuffle_f32x4(q0, q1, 0xDD);  // lane 3
  }
}

// x > 0 ? x : alpha (exp(x) - 1), lane by lane.
RBD_AVX512F_TARGET inline __attribute__((always_inline)) __m512 elu_lanes(__m512 alpha, __m512 x) noexcept {
  const __m512 negative = _mm512_mul_ps(alpha, _mm512_sub_ps(exp_nonpositive_lanes(x), _mm512_set1_ps(1.0f)));
  return _mm512_mask_mov_ps(negative, _mm512_cmp_ps_mask(x, _mm512_setzero_ps(), _CMP_GT_OQ), x);
}

}  // namespace

RBD_AVX512F_TARGET bool conv2d_f32_x86(const Conv2dGeometry& g, const float* in, const float* w, const float* b,
                                       float* out) noexcept {
  const std::uint32_t S = g.in_width + 2u * g.padding;
  const std::uint32_t K = g.kernel;
  const std::uint32_t max_rows = rows_spanned(S) + K;
  if (!available() || g.stride != 1u || K == 0u || K > kMaxKernel || S > kMaxRowWidth ||
      static_cast<std::uint64_t>(g.in_channels) * max_rows * S > kRowWords) {
    return false;
  }
  alignas(64) float rows[kRowWords + kSlackWords];
  Tile t{};
  for (std::uint32_t ky = 0; ky < K; ++ky) {
    for (std::uint32_t kx = 0; kx < K; ++kx) {
      t.offset[ky * K + kx] = ky * S + kx;
    }
  }
  const std::uint32_t total = g.out_height * S;
  const std::size_t plane = static_cast<std::size_t>(g.in_height) * g.in_width;
  t.lanes = tile_lanes(total);
  for (t.q0 = 0; t.q0 < total; t.q0 += t.lanes) {
    t.row0 = t.q0 / S;
    const std::uint32_t first = t.q0 - t.row0 * S;
    // The last element any lane reads, from padded row row0 of a channel.
    const std::size_t reach = first + static_cast<std::size_t>(K - 1u) * (S + 1u) + t.lanes;
    if (g.padding == 0u && static_cast<std::size_t>(t.row0) * S + reach <= plane) {
      t.src = in + static_cast<std::size_t>(t.row0) * S + first;  // unpadded, inside the input
      t.channel_stride = plane;
    } else {
      const std::uint32_t end_row = (t.q0 + t.lanes - 1u) / S;
      const std::uint32_t last = end_row < g.out_height ? end_row : g.out_height - 1u;
      const std::uint32_t count = last - t.row0 + K;  // <= max_rows
      copy_rows(g, S, t.row0, count, in, rows);
      t.src = rows + first;
      t.channel_stride = static_cast<std::size_t>(count) * S;
    }
    if (g.padding != 0u) {
      build_masks(g, S, t);
    }
    conv_tile(g, S, t, w, b, out);
  }
  return true;
}

RBD_AVX512F_TARGET bool dense_f32_x86(std::uint32_t n_in, std::uint32_t n_out, const float* in, const float* w,
                                      const float* b, float* out) noexcept {
  if (!available()) {
    return false;
  }
  for (std::uint32_t o = 0; o < n_out; o += kLanes) {
    const std::uint32_t outputs = n_out - o < kLanes ? n_out - o : kLanes;
    __m512 acc = _mm512_maskz_loadu_ps(first_lanes(outputs), b + o);
    for (std::uint32_t i = 0; i < n_in; i += kLanes) {
      const std::uint32_t inputs = n_in - i < kLanes ? n_in - i : kLanes;
      __m512 column[kLanes];
      load_transposed(w + static_cast<std::size_t>(o) * n_in + i, n_in, outputs, inputs, column);
      for (std::uint32_t k = 0; k < inputs; ++k) {
        acc = _mm512_add_ps(acc, _mm512_mul_ps(column[k], _mm512_set1_ps(in[i + k])));
      }
    }
    _mm512_mask_storeu_ps(out + o, first_lanes(outputs), acc);
  }
  return true;
}

RBD_AVX512F_TARGET bool elu_f32_x86(float alpha, std::uint32_t n, float* x) noexcept {
  if (!available()) {
    return false;
  }
  const __m512 a = _mm512_set1_ps(alpha);
  constexpr std::uint32_t kUnroll = 4;  // independent vectors per step: their polynomials overlap
  std::uint32_t i = 0;
  for (; i + kUnroll * kLanes <= n; i += kUnroll * kLanes) {
    __m512 v[kUnroll];
    for (std::uint32_t u = 0; u < kUnroll; ++u) {
      v[u] = _mm512_loadu_ps(x + i + std::size_t{u} * kLanes);
    }
    for (std::uint32_t u = 0; u < kUnroll; ++u) {
      _mm512_storeu_ps(x + i + std::size_t{u} * kLanes, elu_lanes(a, v[u]));
    }
  }
  for (; i < n; i += kLanes) {
    const __mmask16 m = first_lanes(n - i);
    _mm512_mask_storeu_ps(x + i, m, elu_lanes(a, _mm512_maskz_loadu_ps(m, x + i)));
  }
  return true;
}

RBD_X86_INTRINSICS_END

#else

bool conv2d_f32_x86(const Conv2dGeometry&, const float*, const float*, const float*, float*) noexcept { return false; }
bool dense_f32_x86(std::uint32_t, std::uint32_t, const float*, const float*, const float*, float*) noexcept {
  return false;
}
bool elu_f32_x86(float, std::uint32_t, float*) noexcept { return false; }

#endif

}  // namespace kernels
}  // namespace rbd
