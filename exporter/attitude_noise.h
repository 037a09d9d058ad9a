// The encoder's attitude noise, for the attitude filter's measurement
// (rbd/attitude_filter.h), calibrated without labels on validation
// sequences of W consecutive frames, each encoded by the model file itself
// (docs/model-format.md, "Attitude noise"):
//
// - the noise is the sigma, of a grid, at which the runtime's tracker
//   (rbd/attitude_tracker.h) fed the first `observe` frames of each sequence
//   best predicts the encodings of the other W - observe frames (the mean
//   angle between its rollout and them): the filter's own use, scored
//   against the encoder only;
// - for the report, the residuals' robust scale: the body-frame rotation
//   vectors a = log(R_fit^T R_encoded) of every frame from the state fit
//   (rbd/state_fit.h) of its own sequence, and
//   1.4826 median |a_i| sqrt(3 W / (3 W - 6)), a normal's sigma from its
//   median absolute value, widened for the fit's 6 parameters. The encoder's
//   errors are heavy-tailed and correlated from frame to frame, so this
//   scale of their bulk is smaller than the sigma the filter needs (E91).
// Host code (exceptions on errors), independent of LibTorch.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "model_builder.h"
#include "rbd/dynamics.h"
#include "rbd/linalg.h"

namespace rbd::exporter {

// The sigmas (degrees) the calibration chooses from.
inline constexpr double kNoiseSigmaGridDeg[] = {1.0, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0, 12.0};

struct AttitudeNoiseCalibration {
  AttitudeNoiseSpec noise;           // what the file stores
  std::vector<double> prediction_error_deg;  // per kNoiseSigmaGridDeg: the tracker's mean predicted error
  double residual_scale_rad = 0.0;   // the fit residuals' robust scale (above)
  std::size_t sequences = 0;         // sequences fitted
  std::size_t sequences_failed = 0;  // an encoding or the fit failed: left out
  double median_residual_deg = 0.0;  // of the residuals' angles
  double p90_residual_deg = 0.0;
  double beyond_gate_fraction = 0.0; // residuals whose |a|^2 / sigma^2 exceeds the filter's default gate
};

// One sequence's residuals: the state fit of W >= 3 consecutive attitudes
// (oldest first) under J and the integrator, rolled out over the W frames;
// log(R_fit^T R_encoded) of each. Empty where the fit or its rollout fails.
std::vector<Eigen::Vector3d> state_fit_residuals(const std::vector<rbd::Mat3>& encoded, const rbd::Inertia& inertia,
                                                 const rbd::IntegratorConfig& integrator);

// The robust scale of residuals pooled from sequences of `window` frames
// (the formula above) as noise.measurement_sigma and residual_scale_rad,
// with their angles' median and 90th percentile and the fraction the
// filter's default gate would reject at that sigma. Throws
// std::invalid_argument for no residual or window < 3.
AttitudeNoiseCalibration noise_from_residuals(const std::vector<Eigen::Vector3d>& residuals, std::size_t window);

// The tracker with measurement noise sigma (rad; tracker_config_with_sigma)
// fed frames 0 .. observe-1 of each sequence, rolled out over the rest: the
// mean over sequences of the mean angle (rad) between its attitudes and the
// sequence's; a sequence it does not acquire counts pi.
double tracker_prediction_error(const std::vector<std::vector<rbd::Mat3>>& sequences, std::uint32_t observe,
                                float sigma, const rbd::Inertia& inertia, const rbd::IntegratorConfig& integrator);

// Both steps on encoded sequences (each W > observe + 1 >= 4 attitudes):
// noise.measurement_sigma the grid's best sigma, ties to the smaller.
AttitudeNoiseCalibration calibrate_from_attitudes(const std::vector<std::vector<rbd::Mat3>>& sequences,
                                                  std::uint32_t observe, const rbd::Inertia& inertia,
                                                  const rbd::IntegratorConfig& integrator);

// `sequences`: each W frames of one trajectory, consecutive, oldest first
// (H x W x C uint8, image_bytes each; every sequence the same W), encoded
// by the file and calibrated as calibrate_from_attitudes. Throws
// std::invalid_argument for no sequence, unequal or too short ones, and
// std::runtime_error where no sequence could be encoded and fitted.
AttitudeNoiseCalibration calibrate_attitude_noise(const std::string& model_bytes,
                                                  const std::vector<std::vector<const std::uint8_t*>>& sequences,
                                                  std::size_t image_bytes, std::uint32_t observe);

}  // namespace rbd::exporter
