// The exporter's attitude noise calibration (exporter/attitude_noise.h) on
// the prism-like scene with a known encoder noise: the residuals of
// attitudes from their own sequence's state fit and their robust scale, and
// the tracker's prediction of a sequence's later attitudes that chooses the
// file's sigma.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <iterator>
#include <iostream>
#include <random>
#include <vector>

#include "attitude_noise.h"
#include "prism_scene.h"
#include "rbd/so3.h"

namespace {

constexpr double kPi = 3.14159265358979323846;

rbd::Mat3 from_eigen(const Eigen::Matrix3d& m) {
  rbd::Mat3 R{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R.m[r][c] = static_cast<float>(m(r, c));
  return R;
}

Eigen::Matrix3d to_eigen(const rbd::Mat3& R) {
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = static_cast<double>(R.m[r][c]);
  return m;
}

// `sequences` windows of the scene's motion, each frame turned by a body
// rotation vector drawn from N(0, sigma^2 I); a fraction `flipped` of the
// frames instead turned by a half turn (a face the encoder confused).
std::vector<std::vector<rbd::Mat3>> noisy_sequences(const rbd_test::Scene& scene, int sequences, std::uint32_t window,
                                                    double sigma, double flipped, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const std::vector<rbd::RigidBodyState> truth = scene.states(window * static_cast<std::uint32_t>(sequences));
  std::vector<std::vector<rbd::Mat3>> out;
  for (int s = 0; s < sequences; ++s) {
    std::vector<rbd::Mat3> encoded;
    for (std::uint32_t t = 0; t < window; ++t) {
      const Eigen::Matrix3d R = to_eigen(rbd::quat_to_matrix(truth[static_cast<std::size_t>(s) * window + t].inertial_q_body));
      Eigen::Vector3d a(noise(rng), noise(rng), noise(rng));
      if (u(rng) < flipped) a = Eigen::Vector3d(u(rng) - 0.5, u(rng) - 0.5, 1.0).normalized() * kPi;
      const double angle = a.norm();
      encoded.push_back(angle > 0.0 ? from_eigen(R * Eigen::AngleAxisd(angle, a / angle).toRotationMatrix()) : from_eigen(R));
    }
    out.push_back(std::move(encoded));
  }
  return out;
}

std::vector<Eigen::Vector3d> pooled_residuals(const rbd_test::Scene& scene, int sequences, std::uint32_t window,
                                              double sigma, double flipped, std::uint32_t seed) {
  std::vector<Eigen::Vector3d> all;
  int s = 0;
  for (const std::vector<rbd::Mat3>& encoded : noisy_sequences(scene, sequences, window, sigma, flipped, seed)) {
    const std::vector<Eigen::Vector3d> r = rbd::exporter::state_fit_residuals(encoded, scene.inertia, scene.config);
    EXPECT_EQ(r.size(), window) << s++;
    all.insert(all.end(), r.begin(), r.end());
  }
  return all;
}

TEST(AttitudeNoise, RecoversAKnownEncoderNoiseFromTheStateFit) {
  const rbd_test::Scene scene;
  for (const double sigma_deg : {1.0, 3.0, 6.0}) {
    const double sigma = sigma_deg * kPi / 180.0;
    const auto cal = rbd::exporter::noise_from_residuals(pooled_residuals(scene, 40, 20, sigma, 0.0, 11), 20);
    EXPECT_NEAR(cal.noise.measurement_sigma, sigma, 0.08 * sigma) << sigma_deg;
    EXPECT_EQ(cal.noise.residuals, 800u);
    EXPECT_EQ(cal.noise.window, 20u);
    // A normal's angle: median about 1.54 sigma (chi with 3 d.o.f.), shrunk a little by the fit.
    EXPECT_NEAR(cal.median_residual_deg, 1.54 * sigma_deg, 0.15 * sigma_deg) << sigma_deg;
    EXPECT_LT(cal.beyond_gate_fraction, 0.01);
  }
}

TEST(AttitudeNoise, HalfTurnsDoNotWidenIt) {
  const rbd_test::Scene scene;
  const double sigma = 3.0 * kPi / 180.0;
  const auto cal = rbd::exporter::noise_from_residuals(pooled_residuals(scene, 40, 20, sigma, 0.1, 12), 20);
  EXPECT_NEAR(cal.noise.measurement_sigma, sigma, 0.15 * sigma);
  EXPECT_NEAR(cal.beyond_gate_fraction, 0.1, 0.03);  // the half turns, and only they, are beyond the gate
}

// The tracker's prediction of the later attitudes: exact without noise;
// with a 3 degree noise, a sigma far below it gates good frames out and
// predicts worse than the true one, and the calibration does not choose it.
TEST(AttitudeNoise, TheTrackersPredictionChoosesTheSigma) {
  const rbd_test::Scene scene;
  const double deg = kPi / 180.0;
  const auto clean = noisy_sequences(scene, 10, 30, 0.0, 0.0, 13);
  EXPECT_LT(rbd::exporter::tracker_prediction_error(clean, 10, static_cast<float>(3 * deg), scene.inertia, scene.config),
            0.01 * deg);
  const auto noisy = noisy_sequences(scene, 30, 30, 3.0 * deg, 0.0, 14);
  const double at_truth =
      rbd::exporter::tracker_prediction_error(noisy, 10, static_cast<float>(3 * deg), scene.inertia, scene.config);
  const double far_below =
      rbd::exporter::tracker_prediction_error(noisy, 10, static_cast<float>(0.2 * deg), scene.inertia, scene.config);
  EXPECT_LT(at_truth, 12.0 * deg);  // the encodings it is scored against carry the noise too (mean angle 1.6 sigma)
  EXPECT_GT(far_below, 1.2 * at_truth);
  std::cout << "prediction error at 3 deg " << at_truth / deg << " deg, at 0.2 deg " << far_below / deg << " deg\n";
  const auto cal = rbd::exporter::calibrate_from_attitudes(noisy, 10, scene.inertia, scene.config);
  ASSERT_EQ(cal.prediction_error_deg.size(), std::size(rbd::exporter::kNoiseSigmaGridDeg));
  EXPECT_GE(cal.noise.measurement_sigma, static_cast<float>(1.5 * deg));
  const double chosen = *std::min_element(cal.prediction_error_deg.begin(), cal.prediction_error_deg.end());
  EXPECT_LE(chosen, at_truth / deg + 1e-9);  // 3 degrees is on the grid
  EXPECT_EQ(cal.noise.observed, 10u);
  EXPECT_EQ(cal.noise.window, 30u);
  EXPECT_EQ(cal.noise.residuals, 900u);
  EXPECT_NEAR(cal.residual_scale_rad, 3.0 * deg, 0.2 * 3.0 * deg);
  EXPECT_THROW(rbd::exporter::calibrate_from_attitudes(noisy, 30, scene.inertia, scene.config), std::invalid_argument);
}

TEST(AttitudeNoise, TheRobustScaleAndItsFitCorrection) {
  // Every component 0.01 rad: sigma = 1.4826 x 0.01 x sqrt(3 W / (3 W - 6)).
  const std::vector<Eigen::Vector3d> r(30, Eigen::Vector3d(0.01, -0.01, 0.01));
  EXPECT_NEAR(rbd::exporter::noise_from_residuals(r, 10).noise.measurement_sigma, 1.4826 * 0.01 * std::sqrt(30.0 / 24.0),
              1e-7);
  EXPECT_NEAR(rbd::exporter::noise_from_residuals(r, 3).noise.measurement_sigma, 1.4826 * 0.01 * std::sqrt(9.0 / 3.0),
              1e-7);
  EXPECT_THROW(rbd::exporter::noise_from_residuals({}, 10), std::invalid_argument);
  EXPECT_THROW(rbd::exporter::noise_from_residuals(r, 2), std::invalid_argument);
  EXPECT_TRUE(rbd::exporter::state_fit_residuals({rbd::identity(), rbd::identity()}, rbd_test::Scene().inertia,
                                                 rbd_test::Scene().config)
                  .empty());
}

}  // namespace
