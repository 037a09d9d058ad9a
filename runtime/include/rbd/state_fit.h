// The state from N encoded frames: the torque-free trajectory under J that
// best fits N attitudes of consecutive frames (least squares on SO(3)).
//
// The paper's estimate takes the body rate from one difference of two
// encoded attitudes, so one frame's encoder error of a few degrees becomes a
// rate error of the same size per frame interval, carried over the whole
// prediction. The fit spreads it over N frames: it chooses the initial
// attitude and body rate whose rollout (the same RK4 as rollout()) is
// closest to the N attitudes in a robust sum of ||R_fit,i - R_i||_F^2, so
// that a frame the encoder got badly wrong does not bend the trajectory. It
// is the host trainer's fit_state (host_trainer/trainer/models.h: the same
// starts and steps) in float32, with the Geman-McClure cost where the host's
// is least squares.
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
// Levenberg-Marquardt steps of a fit from each start (each costs 7 rollouts
// of N - 1 steps).
inline constexpr std::uint32_t kFitIterations = 8;
// Starts of a fit: the chord from frame 0, and kFitStarts - 1 others.
inline constexpr std::uint32_t kFitStarts = 4;
// The robust cost's scale c: a frame with squared error e = ||R_fit - R||_F^2
// costs e / (1 + e / c) (Geman-McClure), so a frame 41 degrees off weighs a
// third of its least-squares cost and one half a turn off (a face the
// encoder confused) counts at most c.
inline constexpr float kFitRobustScale = 0.5f;

struct StateFit {
  RigidBodyState first;  // the fitted state at frame 0
  RigidBodyState last;   // the same trajectory at frame N - 1
  float cost;            // sum over the N frames of rho(||R_fit,i - R_i||_F^2), rho(e) = e / (1 + e / c)
  float initial_cost;    // the same for the first start (frame 0, the chord's rate)
};

// Fits n_frames >= 3 attitudes inertial_R_body[0 .. n-1] of frames config.dt
// apart, oldest first, from kFitStarts starts, and keeps the lowest cost.
// Start 0 is frame 0's attitude with the rotation per frame of the chord
// from frame 0 to frame m = max(1, (n - 1) / 4); start j >= 1 takes the rate
// of frames a_j, a_j + 1, a_j = max(1, round(j (n - 2) / (kFitStarts - 1))),
// and carries it back to frame 0 under J (the host fit's starts), so that a
// fit whose first frames are wrong still starts near the others'
// trajectory. Each step solves the damped normal equations of a
// forward-difference Jacobian in the 6 parameters (a small body rotation of
// the start's attitude, the rotation per frame) and is kept only where it
// lowers the cost.
// kInvalidArgument for a null pointer or n_frames outside [3, kMaxFitFrames],
// kNotFinite for a non-finite attitude or result, the integrator's status
// where a rollout fails.
Status fit_state(const Mat3* inertial_R_body, std::uint32_t n_frames, const Inertia& inertia,
                 const IntegratorConfig& config, StateFit* fit) noexcept;

// The same fit of n_frames attitudes that need not be consecutive:
// inertial_R_body[i] is frame frame[i] (strictly increasing, spanning at
// most kMaxFitFrames frames: frame[n-1] - frame[0] < kMaxFitFrames). The
// rollout runs through the missing frames; only the measured ones cost.
// fit->first is the state at frame[0], fit->last at frame[n-1]; the starts'
// rates are per frame (a chord or a pair divided by the frames between).
// With frame[i] = frame[0] + i it is fit_state, bit for bit.
// kInvalidArgument also for a null `frame` or frames out of order or span.
Status fit_state_frames(const Mat3* inertial_R_body, const std::uint32_t* frame, std::uint32_t n_frames,
                        const Inertia& inertia, const IntegratorConfig& config, StateFit* fit) noexcept;

}  // namespace rbd
