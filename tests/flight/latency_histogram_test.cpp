// The flight loop's latency histogram (firmware_examples/linux_flight/
// latency_histogram.h): bucket bounds and percentiles against exact values.
// Plain C++ (no test framework) so that it runs wherever the loop runs, under
// the cross emulators too. Exit status 0 if every check holds.
#include <cstdio>
#include <cstring>

#include "latency_histogram.h"

namespace {

using rbd_flight::LatencyHistogram;

int g_failures = 0;

void check(bool ok, const char* what, long long a, long long b) {
  if (!ok) {
    std::printf("FAILED: %s (%lld, %lld)\n", what, a, b);
    ++g_failures;
  }
}

// Every value lies in its bucket, whose width is at most 1/64 of its lower
// end (one ns below 128 ns), and buckets increase with the value.
void buckets_hold_their_values() {
  long long previous_bucket = -1;
  long long previous_value = -1;
  for (long long v = 0; v < (1LL << 41); v = v < 4096 ? v + 1 : v + v / 97 + 1) {
    const int b = rbd_flight::latency_bucket(v);
    check(b >= 0 && b < LatencyHistogram::kBuckets, "bucket in range", v, b);
    if (b >= LatencyHistogram::kBuckets - 1) {
      check(v >= (1LL << LatencyHistogram::kMaxExponent), "only 2^40 ns and above in the last bucket", v, b);
      continue;
    }
    const long long upper = rbd_flight::latency_bucket_upper_ns(b);
    const long long lower = b == 0 ? 0 : rbd_flight::latency_bucket_upper_ns(b - 1) + 1;
    check(lower <= v && v <= upper, "value inside its bucket", v, b);
    check(upper - lower + 1 <= (lower < 128 ? 1 : lower / 64), "bucket width within 1/64", lower, upper);
    check(b >= previous_bucket && v > previous_value, "buckets increase with the value", previous_bucket, b);
    previous_bucket = b;
    previous_value = v;
  }
  check(rbd_flight::latency_bucket(-5) == 0, "a negative latency counts as 0", rbd_flight::latency_bucket(-5), 0);
}

LatencyHistogram g_histogram;

void reset() { std::memset(static_cast<void*>(&g_histogram), 0, sizeof g_histogram); }

void percentiles_of_known_samples() {
  reset();
  check(rbd_flight::histogram_percentile_ns(g_histogram, 99) == 0, "no samples: 0", 0, 0);
  // 1, 2, ..., 1000 us: p99 is the 990th sample, 990 us, within 1/64 above.
  for (long long us = 1000; us >= 1; --us) {
    rbd_flight::histogram_add(&g_histogram, us * 1000);
  }
  const long long p99 = rbd_flight::histogram_percentile_ns(g_histogram, 99);
  check(p99 >= 990000 && p99 <= 990000 + 990000 / 64, "p99 of 1..1000 us", p99, 990000);
  check(g_histogram.max_ns == 1000000, "the maximum is exact", g_histogram.max_ns, 1000000);
  check(rbd_flight::histogram_percentile_ns(g_histogram, 100) == 1000000, "p100 is the maximum",
        rbd_flight::histogram_percentile_ns(g_histogram, 100), 1000000);
  // 99 ticks of 1 ms and one of 1 s: p99 is 1 ms; with two of 1 s it is 1 s (the exact maximum).
  reset();
  for (int i = 0; i < 99; ++i) {
    rbd_flight::histogram_add(&g_histogram, 1000000);
  }
  rbd_flight::histogram_add(&g_histogram, 1000000000);
  const long long one_slow = rbd_flight::histogram_percentile_ns(g_histogram, 99);
  check(one_slow >= 1000000 && one_slow <= 1000000 + 1000000 / 64, "p99 with one slow tick in 100", one_slow, 1000000);
  reset();
  for (int i = 0; i < 98; ++i) {
    rbd_flight::histogram_add(&g_histogram, 1000000);
  }
  rbd_flight::histogram_add(&g_histogram, 1000000000);
  rbd_flight::histogram_add(&g_histogram, 1000000000);
  check(rbd_flight::histogram_percentile_ns(g_histogram, 99) == 1000000000, "p99 with two slow ticks in 100",
        rbd_flight::histogram_percentile_ns(g_histogram, 99), 1000000000);
  // A latency above the last bucket's start: the maximum still exact.
  rbd_flight::histogram_add(&g_histogram, 5LL << 40);
  check(g_histogram.max_ns == (5LL << 40), "a huge maximum is exact", g_histogram.max_ns, 5LL << 40);
}

}  // namespace

int main() {
  buckets_hold_their_values();
  percentiles_of_known_samples();
  if (g_failures == 0) {
    std::printf("latency histogram: all checks passed\n");
  }
  return g_failures == 0 ? 0 : 1;
}
