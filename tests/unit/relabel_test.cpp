// rbd-relabel's core (tools/relabel.h): the windows cover every frame, a
// clean trajectory comes back unchanged, fitted trajectories through
// encodings with a smooth warp and noise are nearer the truth than the
// encodings, and a window whose fit fails leaves its frames to the others.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <vector>

#include "rbd/dynamics.h"
#include "rbd/so3.h"
#include "relabel.h"
#include "test_support.h"

namespace {

using rbd_test::rotation_angle_between;
using rbd_test::to_eigen;

constexpr double kRadToDeg = 57.29577951308232;

// A prism-like body (principal moments 0.25 : 0.85 : 1) turning about 4
// degrees per frame, the datasets' dt: 101 frames, as a dataset trajectory.
struct Motion {
  rbd::Inertia inertia{};
  rbd::IntegratorConfig config{1e-3f, 2};
  std::vector<rbd::Mat3> truth;
  explicit Motion(std::uint32_t frames) {
    const float s = 1.0f / 2.1f;
    const rbd::Mat3 J{{{0.25f * s, 0.0f, 0.0f}, {0.0f, 0.85f * s, 0.0f}, {0.0f, 0.0f, 1.0f * s}}};
    EXPECT_EQ(rbd::make_inertia(J, &inertia), rbd::Status::kOk);
    rbd::Quat q{};
    EXPECT_EQ(rbd::quat_normalize({0.6f, -0.3f, 0.5f, 0.2f}, &q), rbd::Status::kOk);
    std::vector<rbd::RigidBodyState> states(frames);
    states[0] = {q, rbd::body_momentum_from_angular_velocity({40.0f, -55.0f, 30.0f}, inertia.J)};
    EXPECT_EQ(rbd::rollout(states[0], inertia, config, frames - 1, states.data() + 1, frames - 1), rbd::Status::kOk);
    for (const auto& st : states) truth.push_back(rbd::quat_to_matrix(st.inertial_q_body));
  }
};

// The truth seen through an encoder with a smooth warp (up to 8 degrees about
// a fixed camera axis, slowly varying along the trajectory) and independent
// noise (up to about 3 degrees per axis).
std::vector<rbd::Mat3> encodings(const Motion& m) {
  std::vector<rbd::Mat3> out;
  for (std::uint32_t t = 0; t < m.truth.size(); ++t) {
    const float half = 0.5f * 0.14f * std::sin(0.15f * static_cast<float>(t));
    const float nx = 0.025f * std::sin(12.9898f * t), ny = 0.025f * std::cos(78.233f * t),
                nz = 0.025f * std::sin(37.719f * t + 1.0f);
    rbd::Quat warp{}, noise{};
    EXPECT_EQ(rbd::quat_normalize({std::cos(half), 0.48f * std::sin(half), 0.6f * std::sin(half), 0.64f * std::sin(half)},
                                  &warp),
              rbd::Status::kOk);
    EXPECT_EQ(rbd::quat_normalize({1.0f, nx, ny, nz}, &noise), rbd::Status::kOk);
    out.push_back(rbd::matmul(rbd::quat_to_matrix(warp), rbd::matmul(m.truth[t], rbd::quat_to_matrix(noise))));
  }
  return out;
}

double mean_error_deg(const std::vector<rbd::Mat3>& a, const std::vector<rbd::Mat3>& b) {
  double sum = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) sum += rotation_angle_between(to_eigen(a[i]), to_eigen(b[i]));
  return kRadToDeg * sum / static_cast<double>(a.size());
}

TEST(Relabel, WindowsCoverEveryFrameAndEndAtTheLast) {
  EXPECT_EQ(rbd::tools::window_starts(101, 33, 8), (std::vector<std::uint32_t>{0, 8, 16, 24, 32, 40, 48, 56, 64, 68}));
  EXPECT_EQ(rbd::tools::window_starts(101, 101, 8), (std::vector<std::uint32_t>{0}));
  EXPECT_EQ(rbd::tools::window_starts(10, 3, 4), (std::vector<std::uint32_t>{0, 4, 7}));
  EXPECT_THROW(rbd::tools::window_starts(10, 11, 1), std::invalid_argument);
  EXPECT_THROW(rbd::tools::window_starts(10, 3, 0), std::invalid_argument);
}

TEST(Relabel, ACleanTrajectoryComesBackUnchanged) {
  const Motion m(101);
  std::vector<rbd::Mat3> fitted(m.truth.size());
  for (std::uint32_t window : {101u, 33u}) {
    ASSERT_EQ(rbd::tools::fit_trajectory_attitudes(m.truth.data(), 101, window, 8, m.inertia, m.config, fitted.data()), 0u);
    EXPECT_LT(mean_error_deg(fitted, m.truth), 0.01) << "window " << window;
  }
}

TEST(Relabel, FittedAttitudesAreNearerTheTruthThanWarpedNoisyEncodings) {
  const Motion m(101);
  const std::vector<rbd::Mat3> encoded = encodings(m);
  std::vector<rbd::Mat3> whole(m.truth.size()), windows(m.truth.size());
  ASSERT_EQ(rbd::tools::fit_trajectory_attitudes(encoded.data(), 101, 101, 8, m.inertia, m.config, whole.data()), 0u);
  ASSERT_EQ(rbd::tools::fit_trajectory_attitudes(encoded.data(), 101, 33, 8, m.inertia, m.config, windows.data()), 0u);
  const double e_enc = mean_error_deg(encoded, m.truth), e_whole = mean_error_deg(whole, m.truth),
               e_windows = mean_error_deg(windows, m.truth);
  std::printf("mean error: encoded %.2f deg, fitted to the whole trajectory %.2f deg, to windows of 33 %.2f deg\n",
              e_enc, e_whole, e_windows);
  EXPECT_GT(e_enc, 3.0);  // the test's encoder is bad enough to need it
  EXPECT_LT(e_whole, 0.5 * e_enc);
  EXPECT_LT(e_windows, 0.8 * e_enc);
}

TEST(Relabel, AFailedWindowLeavesItsFramesToTheOthers) {
  const Motion m(40);
  std::vector<rbd::Mat3> encoded = m.truth;
  encoded[2].m[0][0] = std::numeric_limits<float>::quiet_NaN();  // only the first window (frames 0..9) holds it
  std::vector<rbd::Mat3> fitted(encoded.size());
  // Windows start at 0, 5, 10, ..., 30: frames 0..4 are in the first only.
  EXPECT_EQ(rbd::tools::fit_trajectory_attitudes(encoded.data(), 40, 10, 5, m.inertia, m.config, fitted.data()), 1u);
  for (std::uint32_t t = 0; t < 5; ++t) EXPECT_EQ(std::memcmp(&fitted[t], &encoded[t], sizeof(rbd::Mat3)), 0) << t;
  std::vector<rbd::Mat3> rest(fitted.begin() + 5, fitted.end()), rest_truth(m.truth.begin() + 5, m.truth.end());
  EXPECT_LT(mean_error_deg(rest, rest_truth), 0.01);
}

}  // namespace
