// The state from N encoded frames (rbd/state_fit.h): a clean trajectory is
// recovered, noisy frames predict better than the two-frame estimate, wrong
// first frames neither trap the start nor bend the fit, bad arguments get
// statuses. The fit's golden bits are checked with the runtime's other
// golden values (tests/golden/golden_runtime.h: determinism_test and the
// bare-metal image).
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <vector>

#include "rbd/dynamics.h"
#include "rbd/so3.h"
#include "rbd/state_fit.h"
#include "prism_scene.h"
#include "test_support.h"

namespace {

using rbd_test::rotation_angle_between;
using rbd_test::to_eigen;

constexpr double kRadToDeg = 57.29577951308232;

using rbd_test::perturbation;
using rbd_test::Scene;

std::vector<rbd::Mat3> attitudes(const std::vector<rbd::RigidBodyState>& states, std::uint32_t n, float amp) {
  std::vector<rbd::Mat3> R;
  for (std::uint32_t i = 0; i < n; ++i) {
    R.push_back(rbd::quat_to_matrix(rbd::quat_mul(states[i].inertial_q_body, perturbation(i, amp))));
  }
  return R;
}

// Mean angle in degrees between the predicted and the true attitudes.
double mean_error_deg(const std::vector<rbd::RigidBodyState>& predicted, const std::vector<rbd::RigidBodyState>& truth,
                      std::uint32_t first) {
  double sum = 0.0;
  for (std::size_t i = 0; i < predicted.size(); ++i) {
    sum += rotation_angle_between(to_eigen(rbd::quat_to_matrix(predicted[i].inertial_q_body)),
                                  to_eigen(rbd::quat_to_matrix(truth[first + i].inertial_q_body)));
  }
  return kRadToDeg * sum / static_cast<double>(predicted.size());
}

TEST(StateFit, RecoversACleanTrajectory) {
  const Scene scene;
  const std::uint32_t n = 20;
  const auto truth = scene.states(n);
  const auto R = attitudes(truth, n, 0.0f);
  rbd::StateFit fit{};
  ASSERT_EQ(rbd::fit_state(R.data(), n, scene.inertia, scene.config, &fit), rbd::Status::kOk);
  EXPECT_LT(fit.cost, 1e-8f);
  EXPECT_LE(fit.cost, fit.initial_cost);
  EXPECT_LT(rotation_angle_between(to_eigen(rbd::quat_to_matrix(fit.first.inertial_q_body)), to_eigen(R[0])), 1e-4);
  EXPECT_LT(rotation_angle_between(to_eigen(rbd::quat_to_matrix(fit.last.inertial_q_body)), to_eigen(R[n - 1])), 1e-4);
  const Eigen::Vector3d pi_true = to_eigen(scene.initial.pi_body), pi_fit = to_eigen(fit.first.pi_body);
  EXPECT_LT((pi_fit - pi_true).norm(), 1e-3 * pi_true.norm());
}

TEST(StateFit, FromNoisyFramesPredictsFarBetterThanTheTwoFrameEstimate) {
  const Scene scene;
  const std::uint32_t n = 20, horizon = 30;
  const auto truth = scene.states(n + horizon);
  const auto R = attitudes(truth, n, 0.03f);  // up to about 6 degrees per frame
  double noise = 0.0;
  for (std::uint32_t i = 0; i < n; ++i) {
    noise += kRadToDeg * rotation_angle_between(to_eigen(R[i]), to_eigen(rbd::quat_to_matrix(truth[i].inertial_q_body)));
  }
  rbd::StateFit fit{};
  ASSERT_EQ(rbd::fit_state(R.data(), n, scene.inertia, scene.config, &fit), rbd::Status::kOk);
  EXPECT_LT(fit.cost, fit.initial_cost);
  std::vector<rbd::RigidBodyState> from_fit(horizon), from_two(horizon);
  ASSERT_EQ(rbd::rollout(fit.last, scene.inertia, scene.config, horizon, from_fit.data(), horizon), rbd::Status::kOk);
  // The paper's estimate from the last two frames.
  rbd::Vec3 omega{};
  ASSERT_EQ(rbd::body_angular_velocity(R[n - 2], R[n - 1], scene.config.dt, &omega), rbd::Status::kOk);
  rbd::Quat q_last{};
  ASSERT_EQ(rbd::shepperd_quaternion(R[n - 1], &q_last), rbd::Status::kOk);
  const rbd::RigidBodyState two{q_last, rbd::body_momentum_from_angular_velocity(omega, scene.inertia.J)};
  ASSERT_EQ(rbd::rollout(two, scene.inertia, scene.config, horizon, from_two.data(), horizon), rbd::Status::kOk);
  const double fitted = mean_error_deg(from_fit, truth, n), two_frame = mean_error_deg(from_two, truth, n);
  std::printf("frames %.2f deg off on average; 30-step prediction: fitted %.2f deg, two-frame %.2f deg\n",
              noise / n, fitted, two_frame);
  EXPECT_LT(fitted, 0.25 * two_frame);
  EXPECT_LT(fitted, noise / n);
}

TEST(StateFit, FindsTheTrajectoryOfTheOtherFramesWhenTheFirstOnesAreWrong) {
  const Scene scene;
  const std::uint32_t n = 20;
  const auto truth = scene.states(n);
  auto R = attitudes(truth, n, 0.0f);
  // Frames 0 and 1 in another chart: turned by 2.5 rad about z.
  rbd::Quat turn{};
  ASSERT_EQ(rbd::quat_normalize({0.315322362f, 0.0f, 0.0f, 0.948984619f}, &turn), rbd::Status::kOk);
  for (std::uint32_t i = 0; i < 2; ++i) R[i] = rbd::matmul(rbd::quat_to_matrix(turn), R[i]);
  double true_cost = 0.0;  // what the true trajectory costs: the two far frames alone, robustly
  for (std::uint32_t i = 0; i < 2; ++i) {
    const rbd::Mat3 T = rbd::quat_to_matrix(truth[i].inertial_q_body);
    double e = 0.0;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) e += (T.m[a][b] - R[i].m[a][b]) * (T.m[a][b] - R[i].m[a][b]);
    true_cost += e / (1.0 + e / rbd::kFitRobustScale);
  }
  rbd::StateFit fit{};
  ASSERT_EQ(rbd::fit_state(R.data(), n, scene.inertia, scene.config, &fit), rbd::Status::kOk);
  const double last_error = kRadToDeg * rotation_angle_between(to_eigen(rbd::quat_to_matrix(fit.last.inertial_q_body)),
                                                               to_eigen(R[n - 1]));
  std::printf("first start %.3f, fit %.3f, true trajectory %.3f; last frame %.2f deg off\n", fit.initial_cost, fit.cost,
              true_cost, last_error);
  EXPECT_LE(fit.cost, 1.01 * true_cost);
  EXPECT_LT(last_error, 0.5);  // least squares, bent towards the two far frames, ends 13 deg off
}

// Frames that are not consecutive: with frame numbers 0, 1, 2, ... the fit
// is fit_state's bit for bit; with every third frame missing (and the first
// one not frame 0) it still finds the noisy trajectory, through the gaps.
TEST(StateFit, FitsFramesWithGaps) {
  const Scene scene;
  const std::uint32_t span = 30;
  const auto truth = scene.states(span + 1);
  const auto all = attitudes(truth, span + 1, 0.03f);
  std::vector<std::uint32_t> consecutive(20);
  for (std::uint32_t i = 0; i < 20; ++i) consecutive[i] = 7 + i;
  rbd::StateFit a{}, b{};
  ASSERT_EQ(rbd::fit_state(all.data(), 20, scene.inertia, scene.config, &a), rbd::Status::kOk);
  ASSERT_EQ(rbd::fit_state_frames(all.data(), consecutive.data(), 20, scene.inertia, scene.config, &b), rbd::Status::kOk);
  EXPECT_EQ(std::memcmp(&a, &b, sizeof a), 0);
  std::vector<rbd::Mat3> kept;
  std::vector<std::uint32_t> frame;
  for (std::uint32_t t = 1; t <= span; ++t) {
    if (t % 3 == 0) continue;
    kept.push_back(all[t]);
    frame.push_back(t);
  }
  rbd::StateFit gapped{};
  ASSERT_EQ(rbd::fit_state_frames(kept.data(), frame.data(), static_cast<std::uint32_t>(kept.size()), scene.inertia,
                                  scene.config, &gapped), rbd::Status::kOk);
  // fit.last is frame 29 (the last kept), fit.first frame 1.
  const double last_deg = kRadToDeg * rotation_angle_between(to_eigen(rbd::quat_to_matrix(gapped.last.inertial_q_body)),
                                                             to_eigen(rbd::quat_to_matrix(truth[29].inertial_q_body)));
  const double first_deg = kRadToDeg * rotation_angle_between(to_eigen(rbd::quat_to_matrix(gapped.first.inertial_q_body)),
                                                              to_eigen(rbd::quat_to_matrix(truth[1].inertial_q_body)));
  const Eigen::Vector3d pi_true = to_eigen(truth[29].pi_body), pi_fit = to_eigen(gapped.last.pi_body);
  std::printf("gapped fit: first frame %.2f deg, last %.2f deg off, momentum %.1f %% off\n", first_deg, last_deg,
              100.0 * (pi_fit - pi_true).norm() / pi_true.norm());
  EXPECT_LT(last_deg, 2.0);
  EXPECT_LT(first_deg, 2.0);
  EXPECT_LT((pi_fit - pi_true).norm(), 0.05 * pi_true.norm());
  // The frames must increase, and span at most kMaxFitFrames.
  std::vector<std::uint32_t> bad = frame;
  bad[3] = bad[2];
  EXPECT_EQ(rbd::fit_state_frames(kept.data(), bad.data(), 5, scene.inertia, scene.config, &gapped),
            rbd::Status::kInvalidArgument);
  bad = {0, 1, rbd::kMaxFitFrames};
  EXPECT_EQ(rbd::fit_state_frames(kept.data(), bad.data(), 3, scene.inertia, scene.config, &gapped),
            rbd::Status::kInvalidArgument);
  bad = {0, 1, rbd::kMaxFitFrames - 1};
  EXPECT_EQ(rbd::fit_state_frames(kept.data(), bad.data(), 3, scene.inertia, scene.config, &gapped), rbd::Status::kOk);
  EXPECT_EQ(rbd::fit_state_frames(kept.data(), nullptr, 5, scene.inertia, scene.config, &gapped),
            rbd::Status::kInvalidArgument);
}

TEST(StateFit, RefusesBadArgumentsWithStatuses) {
  const Scene scene;
  const auto truth = scene.states(5);
  auto R = attitudes(truth, 5, 0.0f);
  rbd::StateFit fit{};
  EXPECT_EQ(rbd::fit_state(nullptr, 5, scene.inertia, scene.config, &fit), rbd::Status::kInvalidArgument);
  EXPECT_EQ(rbd::fit_state(R.data(), 5, scene.inertia, scene.config, nullptr), rbd::Status::kInvalidArgument);
  EXPECT_EQ(rbd::fit_state(R.data(), 2, scene.inertia, scene.config, &fit), rbd::Status::kInvalidArgument);
  EXPECT_EQ(rbd::fit_state(R.data(), rbd::kMaxFitFrames + 1, scene.inertia, scene.config, &fit),
            rbd::Status::kInvalidArgument);
  EXPECT_EQ(rbd::fit_state(R.data(), 5, scene.inertia, {1e-3f, 0}, &fit), rbd::Status::kInvalidArgument);
  EXPECT_EQ(rbd::fit_state(R.data(), 5, scene.inertia, {0.0f, 1}, &fit), rbd::Status::kNonPositiveTimeStep);
  R[3].m[1][2] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(rbd::fit_state(R.data(), 5, scene.inertia, scene.config, &fit), rbd::Status::kNotFinite);
}

}  // namespace
