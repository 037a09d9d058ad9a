#include "latency_histogram.h"

namespace rbd_flight {

namespace {

constexpr unsigned kSubBits = LatencyHistogram::kSubBits;
constexpr std::uint64_t kLinear = std::uint64_t{1} << (kSubBits + 1u);  // below 128 ns: one bucket per ns

unsigned highest_bit(std::uint64_t v) noexcept {
  unsigned e = 0;
  while ((v >>= 1u) != 0u) {
    ++e;
  }
  return e;
}

}  // namespace

int latency_bucket(std::int64_t ns) noexcept {
  if (ns <= 0) {
    return 0;
  }
  const auto v = static_cast<std::uint64_t>(ns);
  if (v < kLinear) {
    return static_cast<int>(v);
  }
  const unsigned e = highest_bit(v);  // >= kSubBits + 1
  if (e >= static_cast<unsigned>(LatencyHistogram::kMaxExponent)) {
    return LatencyHistogram::kBuckets - 1;
  }
  // v in [2^e, 2^(e+1)): its top kSubBits + 1 bits, 64..127, pick the bucket.
  const unsigned shift = e - kSubBits;
  return static_cast<int>((std::uint64_t{shift} << kSubBits) + (v >> shift));
}

std::int64_t latency_bucket_upper_ns(int bucket) noexcept {
  const auto b = static_cast<std::uint64_t>(bucket);
  if (b < kLinear) {
    return bucket;
  }
  const auto shift = static_cast<unsigned>((b >> kSubBits) - 1u);
  const std::uint64_t top = (b & ((std::uint64_t{1} << kSubBits) - 1u)) + (std::uint64_t{1} << kSubBits);
  return static_cast<std::int64_t>(((top + 1u) << shift) - 1u);
}

void histogram_add(LatencyHistogram* histogram, std::int64_t ns) noexcept {
  ++histogram->counts[latency_bucket(ns)];
  ++histogram->samples;
  if (histogram->samples == 1 || ns > histogram->max_ns) {
    histogram->max_ns = ns;
  }
}

std::int64_t histogram_percentile_ns(const LatencyHistogram& histogram, std::uint32_t percent) noexcept {
  if (histogram.samples == 0) {
    return 0;
  }
  const std::uint64_t rank = (histogram.samples * percent + 99u) / 100u;  // ceil, at least 1
  std::uint64_t seen = 0;
  for (int b = 0; b < LatencyHistogram::kBuckets; ++b) {
    seen += histogram.counts[b];
    if (seen >= rank) {
      const std::int64_t upper = latency_bucket_upper_ns(b);
      return upper < histogram.max_ns ? upper : histogram.max_ns;
    }
  }
  return histogram.max_ns;
}

}  // namespace rbd_flight
