// The state from N encoded frames: the torque-free trajectory under J that
// best fits N attitudes of consecutive frames (least squares on SO(3)).
//
// The paper's estimate takes the body rate from one difference of two
// encoded attitudes, so one frame's encoder error of a few degrees becomes a
// rate error of the same size per frame interval, carried over the whole
// prediction. The fit spreads it over N frames: it chooses the initial
// attitude and body rate whose rollout (the same RK4 as rollout()) is
// closest to the N attitudes in sum ||R_fit,i - R_i||_F^2. It is the host
// trainer's fit_state (host_trainer/trainer/models.h) in float32, with one
// start and a fixed number of Levenberg-Marquardt steps.
//
// No heap; the memory is a few states per call, whatever N is.
#pragma once

#include <cstdint>

#include "rbd/dynamics.h"
#include "rbd/linalg.h"
#include "rbd/status.h"

namespace rbd {

// Most frames a fit takes (bounds its loops).
inline constexpr std::uint32_t kMaxFitFrames = 256;
// Levenberg-Marquardt steps of a fit (each costs 7 rollouts of N - 1 steps).
inline constexpr std::uint32_t kFitIterations = 8;

struct StateFit {
  RigidBodyState first;  // the fitted state at frame 0
  RigidBodyState last;   // the same trajectory at frame N - 1
  float cost;            // sum over the N frames of ||R_fit,i - R_i||_F^2
  float initial_cost;    // the same for the start (frame 0, the chord's rate)
};

// Fits n_frames >= 3 attitudes inertial_R_body[0 .. n-1] of frames config.dt
// apart, oldest first. The start is frame 0's attitude with the rotation per
// frame of the chord from frame 0 to frame m = max(1, (n - 1) / 4); each
// step solves the damped normal equations of a forward-difference Jacobian
// in the 6 parameters (a small body rotation of frame 0's attitude, the
// rotation per frame) and is kept only where it lowers the cost.
// kInvalidArgument for a null pointer or n_frames outside [3, kMaxFitFrames],
// kNotFinite for a non-finite attitude or result, the integrator's status
// where a rollout fails.
Status fit_state(const Mat3* inertial_R_body, std::uint32_t n_frames, const Inertia& inertia,
                 const IntegratorConfig& config, StateFit* fit) noexcept;

}  // namespace rbd
