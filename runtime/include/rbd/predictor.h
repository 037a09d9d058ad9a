// The flight predictor: two camera frames -> attitude, body rate and body
// angular momentum -> deterministic prediction of the motion (and, with a
// decoder, of the images).
//
//   alignas(4) static std::uint8_t arena[32 * 1024];
//   rbd::Predictor predictor;
//   predictor.init(model, arena, sizeof arena);          // kArenaTooSmall if short
//   rbd::EstimatedState s;
//   predictor.estimate_state(frame0, frame1, image_bytes, &s);
//   rbd::RigidBodyState future[30];
//   predictor.rollout(s.state(), 30, future, 30);
//
// No heap, no exceptions; every call returns a Status. All working memory is
// the caller's arena (rbd::required_arena_bytes(model) bytes).
#pragma once

#include <cstddef>
#include <cstdint>

#include "rbd/attitude_tracker.h"
#include "rbd/dynamics.h"
#include "rbd/model.h"
#include "rbd/state_fit.h"

namespace rbd {

struct EstimatedState {
  Mat3 inertial_R_body;  // attitude at frame t (latent body frame -> camera/inertial frame)
  Quat inertial_q_body;  // the same (estimate_state: Shepperd's method, w >= 0)
  Vec3 omega_body;       // body angular velocity from frames t and t+1
  Vec3 pi_body;          // J omega_body
  RigidBodyState state() const noexcept { return {inertial_q_body, pi_body}; }
};

class Predictor {
 public:
  // `model` must outlive the predictor; `arena` must be 4-byte aligned.
  Status init(const Model& model, void* arena, std::size_t arena_bytes) noexcept;

  // Image (H x W x C uint8, row-major, RGB) -> the encoder's 6 numbers and
  // the rotation they define (S^2 x S^2 Gram-Schmidt). kImageMismatch for a
  // wrong byte count; kZeroNorm / kParallelVectors for a degenerate output.
  Status encode(const std::uint8_t* image, std::size_t image_bytes, Mat3* inertial_R_body,
                float latent[6] = nullptr) noexcept;

  // Encodes both frames; omega_body = log(R_t^T R_{t+1}) / dt, pi = J omega.
  // Identical frames give omega = 0 exactly. kRateOutOfRange if the rate
  // turns the body more than kMaxStepRotation per RK4 sub-step (an encoding
  // that flipped; check_step_rotation in rbd/dynamics.h).
  Status estimate_state(const std::uint8_t* frame_t, const std::uint8_t* frame_t1, std::size_t image_bytes,
                        EstimatedState* state) noexcept;

  // From n_frames >= 3 attitudes of consecutive frames (encode()'s, oldest
  // first): the torque-free trajectory under the model's J that best fits
  // them (rbd/state_fit.h), as the state at the last frame, so that
  // rollout(state->state(), ...) predicts the frames after it.
  // inertial_R_body is R(q) of the fitted attitude, omega_body = J^-1 pi.
  // The fit averages the encoder's error over the frames, where
  // estimate_state takes the rate from one difference. `fit` (optional)
  // gets the whole fit. Statuses: those of fit_state, kNotInitialised.
  Status estimate_state_fitted(const Mat3* inertial_R_body, std::uint32_t n_frames, EstimatedState* state,
                               StateFit* fit = nullptr) const noexcept;

  // Tracking frame by frame (rbd/attitude_tracker.h: the attitude filter,
  // acquired by the batch fit), with the model's J and integrator; the
  // caller owns the tracker (about 1.5 KB). filter_update encodes the frame
  // and fuses it (encode()'s statuses, then tracker_measure's);
  // filter_skip is a missing frame. filter_state is the estimate at the
  // last frame (kNotInitialised until the tracker has acquired the body);
  // filter_predict rolls it out as rollout() does. kNotInitialised before
  // init(), kInvalidArgument for a null pointer.
  // The tracker configuration for this model: the defaults with the
  // file's calibrated attitude noise, where it has one
  // (tracker_config_with_sigma); the defaults before init().
  TrackerConfig tracker_config() const noexcept;
  Status filter_init(const TrackerConfig& config, AttitudeTracker* tracker) const noexcept;
  Status filter_update(const std::uint8_t* frame, std::size_t image_bytes, const TrackerConfig& config,
                       AttitudeTracker* tracker, FilterInnovation* innovation = nullptr) noexcept;
  Status filter_skip(const TrackerConfig& config, AttitudeTracker* tracker) const noexcept;
  Status filter_state(const AttitudeTracker& tracker, EstimatedState* state) const noexcept;
  Status filter_predict(const AttitudeTracker& tracker, std::uint32_t n_steps, RigidBodyState* out,
                        std::uint32_t capacity) const noexcept;

  // RK4 with the model's J^-1, dt and sub-steps; out[i] is frame t + 1 + i.
  Status rollout(const RigidBodyState& initial, std::uint32_t n_steps, RigidBodyState* out,
                 std::uint32_t capacity) const noexcept;

  // Rotation -> image (H x W x C uint8), pixels clamp(round(255 x), 0, 255).
  // kNoDecoder if the model has none.
  Status decode(const Mat3& inertial_R_body, std::uint8_t* image, std::size_t image_bytes) noexcept;

  // Highest arena byte any call so far has used (at most required_arena_bytes()).
  std::size_t arena_used_bytes() const noexcept { return used_; }

 private:
  Status run(std::uint32_t network, const void** output) noexcept;

  const Model* model_ = nullptr;
  std::uint8_t* arena_ = nullptr;
  std::size_t second_buffer_offset_ = 0;
  std::size_t used_ = 0;
};

}  // namespace rbd
