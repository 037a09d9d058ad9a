// Golden bit patterns: the runtime's float results must be the same bits on
// every compiler, -O level and CPU. The computations and the committed hashes
// live in tests/golden/golden_runtime.h, shared with the bare-metal image
// (firmware_examples/cortex_m_qemu), so every target checks the same values.
// `./rbd test` runs this test under gcc -O0/-O2/-O3 and clang -O2 on the host
// and under qemu-user for aarch64, armhf and riscv64.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>

#include "golden/golden_runtime.h"

namespace {

void print_hash(const char* name, std::uint64_t h) {
  std::printf("%s hash 0x%016llx\n", name, static_cast<unsigned long long>(h));
}

TEST(Determinism, RolloutBitsMatchGolden) {
  static rbd_golden::Workspace ws;  // 28 KB: static, as on the bare-metal target
  const rbd_golden::Outcome got = rbd_golden::rollout_hash(ws);
  print_hash("rollout", got.hash);
  EXPECT_STREQ(rbd::status_name(got.status), "ok");
  EXPECT_EQ(got.hash, rbd_golden::kRolloutHash);
}

TEST(Determinism, So3BitsMatchGolden) {
  const rbd_golden::Outcome got = rbd_golden::so3_hash();
  print_hash("so3", got.hash);
  EXPECT_STREQ(rbd::status_name(got.status), "ok");
  EXPECT_EQ(got.hash, rbd_golden::kSo3Hash);
}

TEST(Determinism, DetmathBitsMatchGolden) {
  const rbd_golden::Outcome got = rbd_golden::detmath_hash();
  print_hash("detmath", got.hash);
  EXPECT_EQ(got.hash, rbd_golden::kDetmathHash);
}

TEST(Determinism, StateFitBitsMatchGolden) {
  static rbd_golden::Workspace ws;
  const rbd_golden::Outcome got = rbd_golden::state_fit_hash(ws);
  print_hash("state_fit", got.hash);
  EXPECT_STREQ(rbd::status_name(got.status), "ok");
  EXPECT_EQ(got.hash, rbd_golden::kStateFitHash);
}

TEST(Determinism, AttitudeFilterBitsMatchGolden) {
  static rbd_golden::Workspace ws;
  const rbd_golden::Outcome got = rbd_golden::attitude_filter_hash(ws);
  print_hash("attitude_filter", got.hash);
  EXPECT_STREQ(rbd::status_name(got.status), "ok");
  EXPECT_EQ(got.hash, rbd_golden::kAttitudeFilterHash);
}

TEST(Determinism, AttitudeTrackerBitsMatchGolden) {
  static rbd_golden::Workspace ws;
  const rbd_golden::Outcome got = rbd_golden::attitude_tracker_hash(ws);
  print_hash("attitude_tracker", got.hash);
  EXPECT_STREQ(rbd::status_name(got.status), "ok");
  EXPECT_EQ(got.hash, rbd_golden::kAttitudeTrackerHash);
}

TEST(Determinism, AllRuntimeChecksPassAsTheFirmwareRunsThem) {
  static rbd_golden::Workspace ws;
  rbd_golden::Check checks[rbd_golden::kRuntimeCheckCount]{};
  EXPECT_EQ(rbd_golden::run_runtime_checks(ws, checks), 0);
  for (const rbd_golden::Check& c : checks) {
    EXPECT_TRUE(c.passed()) << c.name;
  }
}

}  // namespace
