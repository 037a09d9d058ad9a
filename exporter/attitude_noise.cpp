#include "attitude_noise.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "range_search.h"
#include "rbd/attitude_filter.h"
#include "rbd/attitude_tracker.h"
#include "rbd/so3.h"
#include "rbd/state_fit.h"

namespace rbd::exporter {
namespace {

Eigen::Matrix3d to_eigen(const rbd::Mat3& R) {
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m(r, c) = static_cast<double>(R.m[r][c]);
  return m;
}

// The body-frame rotation vector of R_fit^T R_encoded.
Eigen::Vector3d residual(const rbd::Quat& q_fit, const rbd::Mat3& R_encoded) {
  const Eigen::AngleAxisd aa(
      Eigen::Quaterniond(to_eigen(rbd::quat_to_matrix(q_fit)).transpose() * to_eigen(R_encoded)).normalized());
  return aa.angle() * aa.axis();
}

// The angle (rad) between two attitudes.
double angle_between(const rbd::Quat& q, const rbd::Mat3& R) { return residual(q, R).norm(); }

double quantile(std::vector<double> v, double p) {
  const auto k = static_cast<std::ptrdiff_t>(p * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + k, v.end());
  return v[static_cast<std::size_t>(k)];
}

}  // namespace

std::vector<Eigen::Vector3d> state_fit_residuals(const std::vector<rbd::Mat3>& encoded, const rbd::Inertia& inertia,
                                                 const rbd::IntegratorConfig& integrator) {
  const auto n = static_cast<std::uint32_t>(encoded.size());
  rbd::StateFit fit{};
  if (n < 3 || rbd::fit_state(encoded.data(), n, inertia, integrator, &fit) != rbd::Status::kOk) return {};
  std::vector<rbd::RigidBodyState> later(n - 1);
  if (rbd::rollout(fit.first, inertia, integrator, n - 1, later.data(), n - 1) != rbd::Status::kOk) return {};
  std::vector<Eigen::Vector3d> out{residual(fit.first.inertial_q_body, encoded[0])};
  for (std::uint32_t t = 1; t < n; ++t) out.push_back(residual(later[t - 1].inertial_q_body, encoded[t]));
  return out;
}

AttitudeNoiseCalibration noise_from_residuals(const std::vector<Eigen::Vector3d>& residuals, std::size_t window) {
  if (residuals.empty() || window < 3) throw std::invalid_argument("attitude noise: no residual, or a window below 3");
  std::vector<double> components, angles;
  for (const Eigen::Vector3d& a : residuals) {
    for (int i = 0; i < 3; ++i) components.push_back(std::fabs(a[i]));
    angles.push_back(a.norm() * 180.0 / M_PI);
  }
  const double n_obs = 3.0 * static_cast<double>(window);
  const double sigma = 1.4826 * quantile(components, 0.5) * std::sqrt(n_obs / (n_obs - 6.0));
  AttitudeNoiseCalibration cal;
  cal.noise.measurement_sigma = static_cast<float>(sigma);
  cal.residual_scale_rad = sigma;
  cal.noise.residuals = static_cast<std::uint32_t>(residuals.size());
  cal.noise.window = static_cast<std::uint32_t>(window);
  cal.median_residual_deg = quantile(angles, 0.5);
  cal.p90_residual_deg = quantile(angles, 0.9);
  const double gate = static_cast<double>(rbd::kFilterGateChi2_3dof_999) * sigma * sigma;
  const auto beyond = std::count_if(residuals.begin(), residuals.end(),
                                    [gate](const Eigen::Vector3d& a) { return a.squaredNorm() > gate; });
  cal.beyond_gate_fraction = static_cast<double>(beyond) / static_cast<double>(residuals.size());
  return cal;
}

double tracker_prediction_error(const std::vector<std::vector<rbd::Mat3>>& sequences, std::uint32_t observe,
                                float sigma, const rbd::Inertia& inertia, const rbd::IntegratorConfig& integrator) {
  const rbd::TrackerConfig config = rbd::tracker_config_with_sigma(sigma);
  double sum = 0.0;
  for (const std::vector<rbd::Mat3>& seq : sequences) {
    rbd::AttitudeTracker tracker{};
    rbd::Status st = rbd::tracker_init(config, &tracker);
    for (std::uint32_t t = 0; t < observe && rbd::ok(st); ++t) {
      st = rbd::tracker_measure(seq[t], inertia, integrator, config, &tracker, nullptr);
    }
    const auto rest = static_cast<std::uint32_t>(seq.size()) - observe;
    std::vector<rbd::RigidBodyState> future(rest);
    if (!rbd::ok(st) || !tracker.acquired ||
        !rbd::ok(rbd::rollout(tracker.filter.estimate, inertia, integrator, rest, future.data(), rest))) {
      sum += M_PI;
      continue;
    }
    double e = 0.0;
    for (std::uint32_t j = 0; j < rest; ++j) e += angle_between(future[j].inertial_q_body, seq[observe + j]);
    sum += e / rest;
  }
  return sum / static_cast<double>(sequences.size());
}

AttitudeNoiseCalibration calibrate_from_attitudes(const std::vector<std::vector<rbd::Mat3>>& sequences,
                                                  std::uint32_t observe, const rbd::Inertia& inertia,
                                                  const rbd::IntegratorConfig& integrator) {
  if (sequences.empty()) throw std::invalid_argument("attitude noise: no sequence");
  const std::size_t window = sequences.front().size();
  if (observe < 3 || window < observe + 1) {
    throw std::invalid_argument("attitude noise: sequences of more than `observe` >= 3 frames");
  }
  std::vector<Eigen::Vector3d> residuals;
  for (const std::vector<rbd::Mat3>& seq : sequences) {
    if (seq.size() != window) throw std::invalid_argument("attitude noise: sequences of unequal length");
    const std::vector<Eigen::Vector3d> r = state_fit_residuals(seq, inertia, integrator);
    residuals.insert(residuals.end(), r.begin(), r.end());
  }
  if (residuals.empty()) throw std::runtime_error("attitude noise: no sequence could be fitted");
  AttitudeNoiseCalibration cal = noise_from_residuals(residuals, window);
  double best = 0.0;
  for (const double sigma_deg : kNoiseSigmaGridDeg) {
    const auto sigma = static_cast<float>(sigma_deg * M_PI / 180.0);
    const double e = tracker_prediction_error(sequences, observe, sigma, inertia, integrator);
    cal.prediction_error_deg.push_back(e * 180.0 / M_PI);
    if (cal.prediction_error_deg.size() == 1 || e < best) {
      best = e;
      cal.noise.measurement_sigma = sigma;
    }
  }
  cal.noise.residuals = static_cast<std::uint32_t>(sequences.size() * window);
  cal.noise.observed = observe;
  return cal;
}

AttitudeNoiseCalibration calibrate_attitude_noise(const std::string& model_bytes,
                                                  const std::vector<std::vector<const std::uint8_t*>>& sequences,
                                                  std::size_t image_bytes, std::uint32_t observe) {
  if (sequences.empty()) throw std::invalid_argument("attitude noise: no sequence");
  RuntimeModel rt(model_bytes);
  std::vector<std::vector<rbd::Mat3>> encoded_sequences;
  std::size_t failed = 0;
  for (const auto& frames : sequences) {
    std::vector<rbd::Mat3> encoded(frames.size());
    bool encoded_all = true;
    for (std::size_t t = 0; t < frames.size() && encoded_all; ++t) {
      encoded_all = rt.predictor.encode(frames[t], image_bytes, &encoded[t]) == rbd::Status::kOk;
    }
    if (encoded_all) {
      encoded_sequences.push_back(std::move(encoded));
    } else {
      ++failed;
    }
  }
  if (encoded_sequences.empty()) throw std::runtime_error("attitude noise: no sequence could be encoded");
  AttitudeNoiseCalibration cal = calibrate_from_attitudes(encoded_sequences, observe, rt.model.inertia, rt.model.integrator);
  cal.sequences = encoded_sequences.size();
  cal.sequences_failed = failed;
  return cal;
}

}  // namespace rbd::exporter
