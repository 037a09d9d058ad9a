// The multiplicative EKF on SO(3) x R^3 (rbd/attitude_filter.h) and the
// tracker that acquires it by the batch fit (rbd/attitude_tracker.h). The filter's
// transition matrix is the dynamics' linearisation, its estimate follows
// rollout() bit for bit between measurements, from noisy attitudes it finds
// the rate far better than the two-frame estimate (also with frames
// missing), it gates out a half turn and a far-off frame without moving,
// its covariance stays symmetric positive definite, and bad arguments get
// statuses. The tracker starts at the batch fit of its first frames, bit for
// bit; a stretch of confused faces or a wrong start does not keep it off
// the body; a missing frame propagates and restarts its history.
#include <gtest/gtest.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <vector>

#include "rbd/attitude_filter.h"
#include "rbd/attitude_tracker.h"
#include "rbd/dynamics.h"
#include "rbd/so3.h"
#include "rbd/state_fit.h"
#include "prism_scene.h"
#include "test_support.h"

namespace {

using rbd_test::rotation_angle_between;
using rbd_test::to_eigen;

constexpr double kRadToDeg = 57.29577951308232;

using rbd_test::perturbation;  // (1, a, b, c) normalised, a, b, c uniform in [-amp, amp]: about 2a rad per axis
using rbd_test::Scene;         // the state fit's prism-like body, 4 degrees per frame

constexpr float kAmp = 0.03f;                       // frames up to about 6 degrees off
const float kSigma = 2.0f * kAmp / std::sqrt(3.0f);  // per axis: 2 * (uniform's sd) = 2 amp / sqrt(3)

rbd::Mat3 measured(const rbd::RigidBodyState& truth, std::uint32_t i) {
  return rbd::quat_to_matrix(rbd::quat_mul(truth.inertial_q_body, perturbation(i, kAmp)));
}

rbd::FilterNoise noise() { return {kSigma, 1e-6f, 1e-6f, rbd::kFilterGateChi2_3dof_999}; }

Eigen::Vector3d omega_of(const rbd::RigidBodyState& s, const rbd::Inertia& inertia) {
  return to_eigen(rbd::body_angular_velocity_from_momentum(s.pi_body, inertia.J_inv));
}

// The paper's two-frame state at frame k from the measurements of k - 1 and k.
rbd::RigidBodyState two_frame(const rbd::Mat3& R_prev, const rbd::Mat3& R, const Scene& scene) {
  rbd::Vec3 omega{};
  EXPECT_EQ(rbd::body_angular_velocity(R_prev, R, scene.config.dt, &omega), rbd::Status::kOk);
  rbd::Quat q{};
  EXPECT_EQ(rbd::shepperd_quaternion(R, &q), rbd::Status::kOk);
  return {q, rbd::body_momentum_from_angular_velocity(omega, scene.inertia.J)};
}

// The filter started from the two-frame state of frames 0 and 1, with the
// two-frame rate's own uncertainty: sqrt(2) sigma / dt per axis, times J.
rbd::AttitudeFilter started(const std::vector<rbd::Mat3>& R, const Scene& scene) {
  const float sigma_pi = 1.41421356f * kSigma / scene.config.dt * (1.0f / 2.1f);
  rbd::AttitudeFilter f{};
  EXPECT_EQ(rbd::filter_init(two_frame(R[0], R[1], scene), kSigma, sigma_pi, &f), rbd::Status::kOk);
  return f;
}

// Runs the filter from frame 1 to frame last; frames where drop(i) are missing.
template <typename Drop>
void run(const std::vector<rbd::Mat3>& R, const Scene& scene, std::uint32_t last, Drop drop, rbd::AttitudeFilter* f) {
  for (std::uint32_t i = 2; i <= last; ++i) {
    ASSERT_EQ(rbd::filter_propagate(scene.inertia, scene.config, noise(), f), rbd::Status::kOk) << i;
    if (drop(i)) continue;
    ASSERT_EQ(rbd::filter_update(R[i], noise(), f, nullptr), rbd::Status::kOk) << i;
  }
}

struct Errors {
  double rate_filter = 0.0, rate_two_frame = 0.0;  // |omega - omega_true| / |omega_true|, mean over sequences
  double predicted_filter = 0.0, predicted_two_frame = 0.0;  // 30-step mean attitude error (deg)
  double rate_fit = 0.0, predicted_fit = 0.0;  // the batch state fit of every frame seen (rbd/state_fit.h)
};

// Over 8 noise sequences: the rate after frame `last` and the 30-step
// prediction from it, filter against the two-frame state of frames last - 1, last.
template <typename Drop>
Errors compare(std::uint32_t last, Drop drop) {
  const Scene scene;
  const std::uint32_t horizon = 30;
  const auto truth = scene.states(last + 1 + horizon);
  Errors e;
  const int sequences = 8;
  for (int k = 0; k < sequences; ++k) {
    std::vector<rbd::Mat3> R;
    for (std::uint32_t i = 0; i <= last; ++i) R.push_back(measured(truth[i], i + 1000u * static_cast<std::uint32_t>(k)));
    rbd::AttitudeFilter f = started(R, scene);
    run(R, scene, last, drop, &f);
    const rbd::RigidBodyState two = two_frame(R[last - 1], R[last], scene);
    std::vector<rbd::Mat3> seen;
    for (std::uint32_t i = 0; i <= last; ++i) {
      if (i < 2 || !drop(i)) seen.push_back(R[i]);
    }
    rbd::StateFit fit{};
    const bool dense = seen.size() == R.size();  // the fit takes consecutive frames only
    if (dense) {
      EXPECT_EQ(rbd::fit_state(seen.data(), static_cast<std::uint32_t>(seen.size()), scene.inertia, scene.config, &fit),
                rbd::Status::kOk);
    }
    const Eigen::Vector3d w_true = omega_of(truth[last], scene.inertia);
    e.rate_filter += (omega_of(f.estimate, scene.inertia) - w_true).norm() / w_true.norm() / sequences;
    e.rate_two_frame += (omega_of(two, scene.inertia) - w_true).norm() / w_true.norm() / sequences;
    if (dense) e.rate_fit += (omega_of(fit.last, scene.inertia) - w_true).norm() / w_true.norm() / sequences;
    for (int which = 0; which < (dense ? 3 : 2); ++which) {
      std::vector<rbd::RigidBodyState> out(horizon);
      const rbd::RigidBodyState& from = which == 0 ? f.estimate : (which == 1 ? two : fit.last);
      EXPECT_EQ(rbd::rollout(from, scene.inertia, scene.config, horizon, out.data(), horizon), rbd::Status::kOk);
      double sum = 0.0;
      for (std::uint32_t i = 0; i < horizon; ++i) {
        sum += kRadToDeg * rotation_angle_between(to_eigen(rbd::quat_to_matrix(out[i].inertial_q_body)),
                                                  to_eigen(rbd::quat_to_matrix(truth[last + 1 + i].inertial_q_body)));
      }
      (which == 0 ? e.predicted_filter : (which == 1 ? e.predicted_two_frame : e.predicted_fit)) +=
          sum / horizon / sequences;
    }
  }
  return e;
}

TEST(AttitudeFilter, TransitionMatrixIsTheDynamicsLinearisation) {
  const Scene scene;
  const float h = 5e-4f;
  float Phi[rbd::kFilterStates][rbd::kFilterStates];
  rbd::filter_transition(scene.initial.pi_body, scene.inertia.J_inv, h, Phi);
  // Perturb the state by a small error x, step both by RK4, and read the
  // difference back in the error coordinates: it should be Phi x.
  const double eps = 1e-3;
  for (int col = 0; col < rbd::kFilterStates; ++col) {
    float x[rbd::kFilterStates] = {};
    x[col] = static_cast<float>(col < 3 ? eps : eps * 20.0);  // momentum errors on the momentum's scale
    rbd::Quat dq{};
    ASSERT_EQ(rbd::quat_normalize({1.0f, 0.5f * x[0], 0.5f * x[1], 0.5f * x[2]}, &dq), rbd::Status::kOk);
    const rbd::RigidBodyState perturbed{rbd::quat_mul(scene.initial.inertial_q_body, dq),
                                        rbd::add(scene.initial.pi_body, {x[3], x[4], x[5]})};
    rbd::RigidBodyState a{}, b{};
    ASSERT_EQ(rbd::rk4_step(scene.initial, scene.inertia.J_inv, h, &a), rbd::Status::kOk);
    ASSERT_EQ(rbd::rk4_step(perturbed, scene.inertia.J_inv, h, &b), rbd::Status::kOk);
    const Eigen::Quaterniond e = to_eigen(a.inertial_q_body).conjugate() * to_eigen(b.inertial_q_body);
    const Eigen::Vector3d a_err = 2.0 * e.vec() / e.w();
    const Eigen::Vector3d pi_err = to_eigen(b.pi_body) - to_eigen(a.pi_body);
    for (int row = 0; row < rbd::kFilterStates; ++row) {
      const double got = row < 3 ? a_err[row] : pi_err[row - 3];
      const double want = static_cast<double>(Phi[row][col]) * x[col];
      EXPECT_NEAR(got, want, 0.02 * std::fabs(static_cast<double>(x[col])) + 1e-6) << row << " " << col;
    }
  }
}

TEST(AttitudeFilter, BetweenMeasurementsItsEstimateIsTheRollout) {
  const Scene scene;
  rbd::AttitudeFilter f{};
  ASSERT_EQ(rbd::filter_init(scene.initial, 0.01f, 0.1f, &f), rbd::Status::kOk);
  const std::uint32_t n = 25;
  std::vector<rbd::RigidBodyState> out(n);
  ASSERT_EQ(rbd::rollout(scene.initial, scene.inertia, scene.config, n, out.data(), n), rbd::Status::kOk);
  for (std::uint32_t i = 0; i < n; ++i) {
    ASSERT_EQ(rbd::filter_propagate(scene.inertia, scene.config, noise(), &f), rbd::Status::kOk);
    EXPECT_EQ(std::memcmp(&f.estimate, &out[i], sizeof(rbd::RigidBodyState)), 0) << i;
  }
  EXPECT_EQ(f.steps_since_update, n);
  EXPECT_EQ(f.updates, 0u);
  // The attitude's uncertainty grows without measurements.
  EXPECT_GT(f.P[0][0] + f.P[1][1] + f.P[2][2], 3.0f * 0.01f * 0.01f);
}

TEST(AttitudeFilter, FindsTheRateFarBetterThanTheTwoFrameEstimate) {
  const Errors after10 = compare(11, [](std::uint32_t) { return false; });
  std::printf("after 10 frames: rate error filter %.3f, two-frame %.3f (relative)\n", after10.rate_filter,
              after10.rate_two_frame);
  EXPECT_LT(after10.rate_filter, 0.5 * after10.rate_two_frame);
  const Errors after20 = compare(20, [](std::uint32_t) { return false; });
  std::printf("after 20 frames: rate error filter %.3f, batch fit %.3f; 30-step prediction filter %.2f deg, "
              "batch fit %.2f deg, two-frame %.2f deg\n", after20.rate_filter, after20.rate_fit,
              after20.predicted_filter, after20.predicted_fit, after20.predicted_two_frame);
  EXPECT_LT(after20.predicted_filter, 0.5 * after20.predicted_two_frame);
  // A filter, not a smoother: near the batch fit of the same 21 frames, not below it.
  EXPECT_LT(after20.predicted_filter, 1.5 * after20.predicted_fit);
}

TEST(AttitudeFilter, TracksWithOneFrameInFiveMissing) {
  const Errors e = compare(20, [](std::uint32_t i) { return i % 5 == 0; });
  std::printf("20 %% of frames missing: rate error filter %.3f, two-frame %.3f; 30-step %.2f deg against %.2f deg\n",
              e.rate_filter, e.rate_two_frame, e.predicted_filter, e.predicted_two_frame);
  EXPECT_LT(e.rate_filter, 0.5 * e.rate_two_frame);
  EXPECT_LT(e.predicted_filter, 0.5 * e.predicted_two_frame);
}

TEST(AttitudeFilter, GatesOutAHalfTurnAndAFarOffFrameWithoutMoving) {
  const Scene scene;
  const std::uint32_t last = 20;
  const auto truth = scene.states(last + 3);
  std::vector<rbd::Mat3> R;
  for (std::uint32_t i = 0; i <= last + 2; ++i) R.push_back(measured(truth[i], i));
  rbd::AttitudeFilter f = started(R, scene);
  run(R, scene, last, [](std::uint32_t) { return false; }, &f);
  ASSERT_EQ(rbd::filter_propagate(scene.inertia, scene.config, noise(), &f), rbd::Status::kOk);
  const rbd::AttitudeFilter before = f;
  // A half turn about the body's x axis (a face confused), then 30 degrees off.
  const rbd::Mat3 flip = rbd::matmul(R[last + 1], rbd::Mat3{{{1, 0, 0}, {0, -1, 0}, {0, 0, -1}}});
  const float c = std::cos(0.5236f), s = std::sin(0.5236f);
  const rbd::Mat3 off = rbd::matmul(R[last + 1], rbd::Mat3{{{c, -s, 0}, {s, c, 0}, {0, 0, 1}}});
  for (const rbd::Mat3& bad : {flip, off}) {
    rbd::FilterInnovation info{};
    ASSERT_EQ(rbd::filter_update(bad, noise(), &f, &info), rbd::Status::kOk);
    EXPECT_FALSE(info.accepted);
    EXPECT_GT(info.mahalanobis2, noise().gate);
    EXPECT_EQ(std::memcmp(&f.estimate, &before.estimate, sizeof f.estimate), 0);
    EXPECT_EQ(std::memcmp(f.P, before.P, sizeof f.P), 0);
  }
  EXPECT_EQ(f.rejected, before.rejected + 2u);
  rbd::FilterInnovation info{};
  ASSERT_EQ(rbd::filter_update(R[last + 1], noise(), &f, &info), rbd::Status::kOk);
  EXPECT_TRUE(info.accepted);
  EXPECT_LT(info.mahalanobis2, noise().gate);
  EXPECT_EQ(f.updates, before.updates + 1u);
  EXPECT_EQ(f.steps_since_update, 0u);
  EXPECT_EQ(f.rejected, 2u);  // no good frame of the 20 was gated out
}

TEST(AttitudeFilter, CovarianceStaysSymmetricPositiveDefinite) {
  const Scene scene;
  const std::uint32_t last = 100;
  const auto truth = scene.states(last + 1);
  std::vector<rbd::Mat3> R;
  for (std::uint32_t i = 0; i <= last; ++i) R.push_back(measured(truth[i], 7u * i));
  rbd::AttitudeFilter f = started(R, scene);
  double first_trace = 0.0;
  for (std::uint32_t i = 2; i <= last; ++i) {
    ASSERT_EQ(rbd::filter_propagate(scene.inertia, scene.config, noise(), &f), rbd::Status::kOk);
    ASSERT_EQ(rbd::filter_update(R[i], noise(), &f, nullptr), rbd::Status::kOk);
    Eigen::Matrix<double, 6, 6> P;
    for (int r = 0; r < 6; ++r) {
      for (int c = 0; c < 6; ++c) {
        ASSERT_EQ(f.P[r][c], f.P[c][r]);
        P(r, c) = static_cast<double>(f.P[r][c]);
      }
    }
    const Eigen::LLT<Eigen::Matrix<double, 6, 6>> cholesky(P);
    ASSERT_EQ(cholesky.info(), Eigen::Success) << i;
    if (i == 2) first_trace = P.trace();
  }
  EXPECT_EQ(f.updates, last - 1);
  EXPECT_EQ(f.rejected, 0u);
  // The attitude's uncertainty settles below the measurement's.
  EXPECT_LT(f.P[0][0] + f.P[1][1] + f.P[2][2], 3.0f * kSigma * kSigma);
  EXPECT_LT(static_cast<double>(f.P[3][3] + f.P[4][4] + f.P[5][5]), first_trace);
}

TEST(AttitudeFilter, BadArgumentsGetStatuses) {
  const Scene scene;
  rbd::AttitudeFilter f{};
  const float nan = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(rbd::filter_init(scene.initial, 0.01f, 0.1f, nullptr), rbd::Status::kInvalidArgument);
  EXPECT_EQ(rbd::filter_init(scene.initial, 0.0f, 0.1f, &f), rbd::Status::kNotPositiveDefinite);
  EXPECT_EQ(rbd::filter_init(scene.initial, 0.01f, nan, &f), rbd::Status::kNotFinite);
  rbd::RigidBodyState zero = scene.initial;
  zero.inertial_q_body = {0.0f, 0.0f, 0.0f, 0.0f};
  EXPECT_EQ(rbd::filter_init(zero, 0.01f, 0.1f, &f), rbd::Status::kZeroNorm);
  ASSERT_EQ(rbd::filter_init(scene.initial, 0.01f, 0.1f, &f), rbd::Status::kOk);
  const rbd::AttitudeFilter before = f;
  rbd::FilterNoise bad = noise();
  bad.gate = 0.0f;
  EXPECT_EQ(rbd::check_filter_noise(bad), rbd::Status::kInvalidArgument);
  EXPECT_EQ(rbd::filter_propagate(scene.inertia, scene.config, bad, &f), rbd::Status::kInvalidArgument);
  bad = noise();
  bad.measurement_sigma = nan;
  EXPECT_EQ(rbd::filter_update(rbd::identity(), bad, &f, nullptr), rbd::Status::kNotFinite);
  EXPECT_EQ(rbd::filter_propagate(scene.inertia, {1e-3f, 0}, noise(), &f), rbd::Status::kInvalidArgument);
  EXPECT_EQ(rbd::filter_propagate(scene.inertia, {0.0f, 1}, noise(), &f), rbd::Status::kNonPositiveTimeStep);
  EXPECT_EQ(rbd::filter_propagate(scene.inertia, scene.config, noise(), nullptr), rbd::Status::kInvalidArgument);
  rbd::Mat3 R = rbd::identity();
  R.m[1][2] = nan;
  EXPECT_EQ(rbd::filter_update(R, noise(), &f, nullptr), rbd::Status::kNotFinite);
  EXPECT_EQ(rbd::filter_update(rbd::identity(), noise(), nullptr, nullptr), rbd::Status::kInvalidArgument);
  // A rate beyond RK4's step is refused, as by rollout().
  rbd::AttitudeFilter fast = f;
  fast.estimate.pi_body = rbd::scale(fast.estimate.pi_body, 1e4f);
  EXPECT_EQ(rbd::filter_propagate(scene.inertia, scene.config, noise(), &fast), rbd::Status::kRateOutOfRange);
  EXPECT_EQ(std::memcmp(&f, &before, sizeof f), 0);
}

rbd::TrackerConfig tracker_config() {
  rbd::TrackerConfig c = rbd::default_tracker_config();
  c.noise = noise();
  return c;
}

double attitude_error_deg(const rbd::RigidBodyState& a, const rbd::RigidBodyState& truth) {
  return kRadToDeg * rotation_angle_between(to_eigen(rbd::quat_to_matrix(a.inertial_q_body)),
                                            to_eigen(rbd::quat_to_matrix(truth.inertial_q_body)));
}

TEST(AttitudeTracker, AcquiresAtTheBatchFitOfItsFirstFrames) {
  const Scene scene;
  const auto truth = scene.states(12);
  const rbd::TrackerConfig config = tracker_config();
  rbd::AttitudeTracker t{};
  ASSERT_EQ(rbd::tracker_init(config, &t), rbd::Status::kOk);
  std::vector<rbd::Mat3> R;
  for (std::uint32_t i = 0; i < 12; ++i) {
    R.push_back(measured(truth[i], i));
    rbd::FilterInnovation info{};
    ASSERT_EQ(rbd::tracker_measure(R.back(), scene.inertia, scene.config, config, &t, &info), rbd::Status::kOk);
    EXPECT_EQ(t.acquired, i + 1 >= config.acquire_frames) << i;
    if (i + 1 == config.acquire_frames) {
      rbd::StateFit fit{};
      ASSERT_EQ(rbd::fit_state(R.data(), config.acquire_frames, scene.inertia, scene.config, &fit), rbd::Status::kOk);
      EXPECT_EQ(std::memcmp(&t.filter.estimate, &fit.last, sizeof fit.last), 0);
      EXPECT_FALSE(info.accepted);  // the acquiring frame is the fit's, not an update
    }
  }
  EXPECT_EQ(t.acquisitions, 1u);
  EXPECT_EQ(t.filter.updates, 12u - config.acquire_frames);
  EXPECT_LT(attitude_error_deg(t.filter.estimate, truth[11]), 3.0);
}

TEST(AttitudeTracker, ConfusedFacesAndAWrongStartDoNotKeepItOffTheBody) {
  const Scene scene;
  const std::uint32_t n = 40;
  const auto truth = scene.states(n);
  const rbd::Mat3 half_turn{{{1, 0, 0}, {0, -1, 0}, {0, 0, -1}}};
  const rbd::TrackerConfig config = tracker_config();
  // Frames 12 .. 15 show a confused face: gated out, then the fit of all the
  // frames kept follows the others.
  rbd::AttitudeTracker t{};
  ASSERT_EQ(rbd::tracker_init(config, &t), rbd::Status::kOk);
  for (std::uint32_t i = 0; i < n; ++i) {
    const rbd::Mat3 R = i >= 12 && i < 16 ? rbd::matmul(measured(truth[i], i), half_turn) : measured(truth[i], i);
    ASSERT_EQ(rbd::tracker_measure(R, scene.inertia, scene.config, config, &t, nullptr), rbd::Status::kOk) << i;
  }
  EXPECT_GE(t.gated, 3u);
  EXPECT_LT(attitude_error_deg(t.filter.estimate, truth[n - 1]), 3.0);
  // The first six frames are a half turn off throughout: the tracker
  // acquires that, gates out the true frames after it, and acquires the body
  // again once they outnumber the wrong ones.
  rbd::AttitudeTracker w{};
  ASSERT_EQ(rbd::tracker_init(config, &w), rbd::Status::kOk);
  for (std::uint32_t i = 0; i < n; ++i) {
    const rbd::Mat3 R = i < 6 ? rbd::matmul(measured(truth[i], i), half_turn) : measured(truth[i], i);
    ASSERT_EQ(rbd::tracker_measure(R, scene.inertia, scene.config, config, &w, nullptr), rbd::Status::kOk) << i;
  }
  EXPECT_GE(w.acquisitions, 2u);
  EXPECT_LT(attitude_error_deg(w.filter.estimate, truth[n - 1]), 3.0);
}

// A missing frame is a gap in the history, not its end: before
// acquisition, five measured frames with a gap among them acquire the body,
// at the fit of those frames through the gap; after it, a miss is the
// rollout's step.
TEST(AttitudeTracker, AMissingFramePropagatesAndKeepsTheHistory) {
  const Scene scene;
  const auto truth = scene.states(40);
  const rbd::TrackerConfig config = tracker_config();
  rbd::AttitudeTracker t{};
  ASSERT_EQ(rbd::tracker_init(config, &t), rbd::Status::kOk);
  std::vector<rbd::Mat3> kept;
  const std::vector<std::uint32_t> kept_frames = {0, 1, 2, 4, 5};
  for (std::uint32_t i = 0; i < 6; ++i) {
    if (i == 3) {
      ASSERT_EQ(rbd::tracker_miss(scene.inertia, scene.config, config, &t), rbd::Status::kOk);
      EXPECT_EQ(t.history_count, 3u);
      EXPECT_FALSE(t.acquired);
      continue;
    }
    kept.push_back(measured(truth[i], i));
    ASSERT_EQ(rbd::tracker_measure(kept.back(), scene.inertia, scene.config, config, &t, nullptr), rbd::Status::kOk);
  }
  ASSERT_TRUE(t.acquired);
  rbd::StateFit fit{};
  ASSERT_EQ(rbd::fit_state_frames(kept.data(), kept_frames.data(), 5, scene.inertia, scene.config, &fit),
            rbd::Status::kOk);
  EXPECT_EQ(std::memcmp(&t.filter.estimate, &fit.last, sizeof fit.last), 0);
  EXPECT_EQ(t.frame, 6u);
  // After it, a miss is the rollout's step, and the history keeps its frames.
  const rbd::AttitudeTracker before = t;
  rbd::RigidBodyState next{};
  ASSERT_EQ(rbd::rollout(before.filter.estimate, scene.inertia, scene.config, 1, &next, 1), rbd::Status::kOk);
  ASSERT_EQ(rbd::tracker_miss(scene.inertia, scene.config, config, &t), rbd::Status::kOk);
  EXPECT_EQ(std::memcmp(&t.filter.estimate, &next, sizeof next), 0);
  EXPECT_EQ(t.history_count, before.history_count);
  EXPECT_EQ(t.filter.steps_since_update, before.filter.steps_since_update + 1u);
  for (std::uint32_t i = 7; i < 40; ++i) {
    if (i % 3 == 0) {
      ASSERT_EQ(rbd::tracker_miss(scene.inertia, scene.config, config, &t), rbd::Status::kOk);
    } else {
      ASSERT_EQ(rbd::tracker_measure(measured(truth[i], i), scene.inertia, scene.config, config, &t, nullptr),
                rbd::Status::kOk);
    }
  }
  EXPECT_LT(attitude_error_deg(t.filter.estimate, truth[39]), 3.0);
  EXPECT_EQ(t.acquisitions, 1u);
  // The history spans at most kTrackerSpan frames, its numbers counted from its oldest.
  EXPECT_LE(t.frame - t.history_frame[0], rbd::kTrackerSpan);
  EXPECT_EQ(t.history_frame[0], 0u);
  EXPECT_EQ(t.history_frame[t.history_count - 1], t.frame - 2u);  // frame 38; 39 was missing
}

// A long stretch of missing frames: the history empties once every frame
// kept is beyond the span, and the tracker still runs.
TEST(AttitudeTracker, TheHistoryForgetsFramesBeyondItsSpan) {
  const Scene scene;
  const auto truth = scene.states(8);
  const rbd::TrackerConfig config = tracker_config();
  rbd::AttitudeTracker t{};
  ASSERT_EQ(rbd::tracker_init(config, &t), rbd::Status::kOk);
  for (std::uint32_t i = 0; i < 3; ++i) {
    ASSERT_EQ(rbd::tracker_measure(measured(truth[i], i), scene.inertia, scene.config, config, &t, nullptr),
              rbd::Status::kOk);
  }
  for (std::uint32_t i = 0; i < rbd::kTrackerSpan; ++i) {
    ASSERT_EQ(rbd::tracker_miss(scene.inertia, scene.config, config, &t), rbd::Status::kOk);
    EXPECT_LE(t.frame - (t.history_count > 0 ? t.history_frame[0] : t.frame), rbd::kTrackerSpan);
  }
  EXPECT_EQ(t.history_count, 0u);
  EXPECT_EQ(t.frame, 0u);  // rebased: nothing older is kept
  EXPECT_FALSE(t.acquired);
}

// A filter that cannot be propagated (its rate beyond RK4's step) loses the
// body instead of stopping the tracker: it is acquired again from the history.
TEST(AttitudeTracker, AFilterThatCannotBePropagatedLosesTheBody) {
  const Scene scene;
  const auto truth = scene.states(20);
  const rbd::TrackerConfig config = tracker_config();
  rbd::AttitudeTracker t{};
  ASSERT_EQ(rbd::tracker_init(config, &t), rbd::Status::kOk);
  for (std::uint32_t i = 0; i < 6; ++i) {
    ASSERT_EQ(rbd::tracker_measure(measured(truth[i], i), scene.inertia, scene.config, config, &t, nullptr),
              rbd::Status::kOk);
  }
  ASSERT_TRUE(t.acquired);
  t.filter.estimate.pi_body = rbd::scale(t.filter.estimate.pi_body, 1e4f);  // a flipped encoding's rate, say
  ASSERT_EQ(rbd::tracker_miss(scene.inertia, scene.config, config, &t), rbd::Status::kOk);
  EXPECT_FALSE(t.acquired);
  EXPECT_EQ(t.lost, 1u);
  for (std::uint32_t i = 7; i < 20; ++i) {
    ASSERT_EQ(rbd::tracker_measure(measured(truth[i], i), scene.inertia, scene.config, config, &t, nullptr),
              rbd::Status::kOk);
  }
  ASSERT_TRUE(t.acquired);
  EXPECT_EQ(t.acquisitions, 2u);
  EXPECT_LT(attitude_error_deg(t.filter.estimate, truth[19]), 3.0);
  // The same through tracker_measure.
  t.filter.estimate.pi_body = rbd::scale(t.filter.estimate.pi_body, 1e4f);
  ASSERT_EQ(rbd::tracker_measure(measured(truth[19], 19), scene.inertia, scene.config, config, &t, nullptr),
            rbd::Status::kOk);
  EXPECT_EQ(t.lost, 2u);
}

TEST(AttitudeTracker, BadArgumentsGetStatuses) {
  const Scene scene;
  rbd::TrackerConfig config = tracker_config();
  rbd::AttitudeTracker t{};
  EXPECT_EQ(rbd::tracker_init(config, nullptr), rbd::Status::kInvalidArgument);
  config.acquire_frames = 2;
  EXPECT_EQ(rbd::tracker_init(config, &t), rbd::Status::kInvalidArgument);
  config.acquire_frames = rbd::kTrackerHistory + 1;
  EXPECT_EQ(rbd::tracker_init(config, &t), rbd::Status::kInvalidArgument);
  config = tracker_config();
  config.reacquire_after = 0;
  EXPECT_EQ(rbd::tracker_init(config, &t), rbd::Status::kInvalidArgument);
  config = tracker_config();
  config.noise.gate = -1.0f;
  EXPECT_EQ(rbd::tracker_init(config, &t), rbd::Status::kInvalidArgument);
  config = tracker_config();
  ASSERT_EQ(rbd::tracker_init(config, &t), rbd::Status::kOk);
  rbd::Mat3 R = rbd::identity();
  R.m[0][0] = std::numeric_limits<float>::infinity();
  EXPECT_EQ(rbd::tracker_measure(R, scene.inertia, scene.config, config, &t, nullptr), rbd::Status::kNotFinite);
  EXPECT_EQ(t.history_count, 0u);
  EXPECT_EQ(rbd::tracker_measure(rbd::identity(), scene.inertia, scene.config, config, nullptr, nullptr),
            rbd::Status::kInvalidArgument);
  EXPECT_EQ(rbd::tracker_miss(scene.inertia, scene.config, config, nullptr), rbd::Status::kInvalidArgument);
}

}  // namespace
