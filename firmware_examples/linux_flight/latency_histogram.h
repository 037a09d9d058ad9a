// A fixed-size histogram of tick latencies (ns) for the flight loop's max
// and p99: no sample is stored, nothing is sorted, nothing is allocated.
//
// Log-linear buckets: every value below 128 ns has its own bucket, and each
// power-of-two range above is split into 64 equal buckets, so a quantile is
// known to within 1/64 (1.6 %) of its value. Values from 2^40 ns (18 min)
// up share the last bucket; the maximum is kept exactly.
#pragma once

#include <cstdint>

namespace rbd_flight {

struct LatencyHistogram {
  static constexpr int kSubBits = 6;                      // 64 buckets per power of two
  static constexpr int kMaxExponent = 40;                 // 2^40 ns and above: the last bucket
  static constexpr int kBuckets = (kMaxExponent - kSubBits + 2) << kSubBits;  // 2,304
  std::uint64_t counts[kBuckets];
  std::uint64_t samples;
  std::int64_t max_ns;
};

// Bucket of a latency (negative counts as 0).
int latency_bucket(std::int64_t ns) noexcept;

// The largest latency that falls in `bucket`.
std::int64_t latency_bucket_upper_ns(int bucket) noexcept;

void histogram_add(LatencyHistogram* histogram, std::int64_t ns) noexcept;

// The latency that `percent` % of the samples do not exceed: the upper end of
// the bucket that holds the sample of rank ceil(percent/100 n), and never
// more than the maximum. 0 without samples.
std::int64_t histogram_percentile_ns(const LatencyHistogram& histogram, std::uint32_t percent) noexcept;

}  // namespace rbd_flight
