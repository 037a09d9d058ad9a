// Golden bit patterns: the runtime's float results must be the same bits on
// every compiler, -O level and CPU. Each expected hash below was produced by
// this test and committed; a change to it needs a commit that says why.
// `./rbd test` runs this test under gcc -O3, gcc -O0 and clang -O2.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <vector>

#include "rbd/detmath.h"
#include "rbd/dynamics.h"
#include "rbd/so3.h"
#include "test_support.h"

namespace {

std::uint64_t rollout_hash() {
  // The uniform prism tumbling about a generic axis, 1,000 steps of 1e-3 s.
  rbd::Inertia inertia{};
  const rbd::Mat3 J{{{0.41666666f, 0.0f, 0.0f}, {0.0f, 1.4166666f, 0.0f}, {0.0f, 0.0f, 1.6666666f}}};
  EXPECT_EQ(rbd::make_inertia(J, &inertia), rbd::Status::kOk);
  const rbd::RigidBodyState initial{{0.5f, -0.5f, 0.5f, 0.5f}, {28.0f, 30.0f, -28.5f}};
  std::vector<rbd::RigidBodyState> out(1000);
  EXPECT_EQ(rbd::rollout(initial, inertia, {1e-3f, 1}, 1000, out.data(), 1000), rbd::Status::kOk);
  rbd_test::BitHash h;
  for (const auto& s : out) {
    h.add(s.inertial_q_body.w);
    h.add(s.inertial_q_body.x);
    h.add(s.inertial_q_body.y);
    h.add(s.inertial_q_body.z);
    h.add(s.pi_body.x);
    h.add(s.pi_body.y);
    h.add(s.pi_body.z);
  }
  return h.value();
}

std::uint64_t so3_hash() {
  // A fixed sweep of encoder-like 6-vectors through S^2 x S^2, Shepperd,
  // the log map and the two-frame velocity.
  rbd_test::BitHash h;
  rbd::Mat3 previous = rbd::identity();
  for (int i = 0; i < 2000; ++i) {
    const float t = static_cast<float>(i) * 0.01f;
    // Inputs from exact float operations only (no libm), so the inputs are
    // the same bits everywhere too.
    const float z[6] = {1.0f - t * 0.5f, t * t * 0.1f - 1.0f, 0.3f + t, -t, 2.0f - t * 0.25f, t * 0.75f - 0.5f};
    rbd::Mat3 R{};
    if (rbd::s2s2_to_rotation(z, &R) != rbd::Status::kOk) {
      h.add(-1.0f);
      continue;
    }
    rbd::Quat q{};
    EXPECT_EQ(rbd::shepperd_quaternion(R, &q), rbd::Status::kOk);
    rbd::Vec3 omega{};
    EXPECT_EQ(rbd::body_angular_velocity(previous, R, 1e-3f, &omega), rbd::Status::kOk);
    for (float f : {q.w, q.x, q.y, q.z, omega.x, omega.y, omega.z}) {
      h.add(f);
    }
    previous = R;
  }
  return h.value();
}

std::uint64_t detmath_hash() {
  rbd_test::BitHash h;
  for (int i = -5000; i <= 5000; ++i) {
    const float x = static_cast<float>(i) / 5000.0f;
    h.add(rbd::detmath::acos(x));
    h.add(rbd::detmath::atan2(x, 1.0f - x * x * 0.5f));
    h.add(rbd::detmath::atan(x * 300.0f));
  }
  return h.value();
}

TEST(Determinism, RolloutBitsMatchGolden) {
  const std::uint64_t h = rollout_hash();
  std::printf("rollout hash 0x%016llx\n", static_cast<unsigned long long>(h));
  EXPECT_EQ(h, 0x126e7060b8b58ff0ull);
}

TEST(Determinism, So3BitsMatchGolden) {
  const std::uint64_t h = so3_hash();
  std::printf("so3 hash 0x%016llx\n", static_cast<unsigned long long>(h));
  EXPECT_EQ(h, 0xb7eaa04a65965558ull);
}

TEST(Determinism, DetmathBitsMatchGolden) {
  const std::uint64_t h = detmath_hash();
  std::printf("detmath hash 0x%016llx\n", static_cast<unsigned long long>(h));
  EXPECT_EQ(h, 0xe94bc43a65972ff9ull);
}

}  // namespace
