// The prism-like scene that the state fit's and the attitude filter's tests
// share: a body, its rollout, and small rotations made of runtime arithmetic
// only (the same bits on every target) to turn its frames by.
#pragma once

#include <gtest/gtest.h>

#include <cstdint>
#include <vector>

#include "rbd/dynamics.h"
#include "rbd/so3.h"

namespace rbd_test {

// A prism-like body (principal moments 0.25 : 0.85 : 1, trace 1) turning
// about 4 degrees per frame, the datasets' dt.
struct Scene {
  rbd::Inertia inertia{};
  rbd::IntegratorConfig config{1e-3f, 2};
  rbd::RigidBodyState initial{};
  Scene() {
    const float s = 1.0f / 2.1f;
    const rbd::Mat3 J{{{0.25f * s, 0.0f, 0.0f}, {0.0f, 0.85f * s, 0.0f}, {0.0f, 0.0f, 1.0f * s}}};
    EXPECT_EQ(rbd::make_inertia(J, &inertia), rbd::Status::kOk);
    rbd::Quat q{};
    EXPECT_EQ(rbd::quat_normalize({0.6f, -0.3f, 0.5f, 0.2f}, &q), rbd::Status::kOk);
    initial = {q, rbd::body_momentum_from_angular_velocity({40.0f, -55.0f, 30.0f}, inertia.J)};
  }
  // Frames 0 .. n-1 of the motion.
  std::vector<rbd::RigidBodyState> states(std::uint32_t n) const {
    std::vector<rbd::RigidBodyState> out(n);
    out[0] = initial;
    EXPECT_EQ(rbd::rollout(initial, inertia, config, n - 1, out.data() + 1, n - 1), rbd::Status::kOk);
    return out;
  }
};

// A small rotation made of runtime arithmetic only (the same bits on every
// target): (1, a, b, c) normalised, a, b, c in [-amp, amp] from an integer hash.
inline rbd::Quat perturbation(std::uint32_t i, float amp) {
  auto u = [](std::uint32_t x) {
    x ^= x >> 16;
    x *= 0x7feb352du;
    x ^= x >> 15;
    x *= 0x846ca68bu;
    x ^= x >> 16;
    return static_cast<float>(x % 2001u) / 1000.0f - 1.0f;  // [-1, 1]
  };
  rbd::Quat q{};
  EXPECT_EQ(rbd::quat_normalize({1.0f, amp * u(3 * i + 1), amp * u(3 * i + 2), amp * u(3 * i + 3)}, &q), rbd::Status::kOk);
  return q;
}

}  // namespace rbd_test
