// A multiplicative (error-state) extended Kalman filter on SO(3) x R^3: the
// learned dynamics as the process model, the encoder's attitude as the
// measurement (Markley, "Attitude Error Representations for Kalman
// Filtering", JGCD 26(2), 2003; Markley and Crassidis, "Fundamentals of
// Spacecraft Attitude Determination and Control", 2014, ch. 6).
//
// State: the attitude q (body -> inertial) and the body momentum Pi. The
// filter keeps the estimate (q^, Pi^) and the covariance P of the error
// x = (a, dPi) in R^6, where q = q^ (x) dq(a), dq(a) = (2, a) / sqrt(4 + |a|^2)
// (a: twice the Gibbs vector of the body-frame error, the attitude error
// in radians to first order; exact without sin, cos or atan), Pi = Pi^ + dPi.
//
// Propagation (one frame interval, config.substeps RK4 sub-steps of h):
// the estimate by rk4_step, the same steps as rollout(), so the filter's
// prediction is the predictor's; the covariance by the transition matrix
// Phi = I + F h + F^2 h^2 / 2 of the linearised dynamics at the sub-step's
// start,
//
//   F = [ -[w]x   J^-1            ]     w = J^-1 Pi^,
//       [  0      [Pi]x J^-1 - [w]x ]
//
// then P <- Phi P Phi^T + Q h, Q = diag(q_att I, q_pi I) (noise.process_*).
//
// Update with a measured attitude R_m: the innovation is a of the error
// quaternion conj(q^) (x) q(R_m) (sign chosen with a non-negative scalar
// part), H = [I 0], S = P_aa + sigma^2 I. A measurement whose Mahalanobis
// distance a^T S^-1 a exceeds noise.gate (or whose error is a half turn,
// where a is unbounded) is rejected: the estimate and P stay as they were
// (outlier rejection; a missing frame is a propagation without an update).
// Otherwise K = P H^T S^-1, q^ <- q^ (x) dq(K_a a), Pi^ <- Pi^ + K_pi a,
// P <- (I - K H) P (I - K H)^T + sigma^2 K K^T (Joseph form, symmetric by
// construction), then symmetrised.
//
// Flight rules: no heap, bounded loops (6 x 6 matrices, substeps <=
// kMaxSubsteps), statuses, float32 with a fixed order of every sum.
#pragma once

#include <cstdint>

#include "rbd/dynamics.h"
#include "rbd/linalg.h"
#include "rbd/status.h"

namespace rbd {

inline constexpr int kFilterStates = 6;  // a (3), dPi (3)

struct FilterNoise {
  float measurement_sigma;  // the encoder's attitude error per axis, 1 sigma (rad), > 0
  float process_attitude;   // attitude random walk density (rad^2 / s), >= 0
  float process_momentum;   // momentum random walk density (Pi units^2 / s), >= 0
  float gate;               // Mahalanobis distance^2 above which a measurement is rejected (3 d.o.f.), > 0
};

// The chi-square 99.9 % point for 3 degrees of freedom: a default gate.
inline constexpr float kFilterGateChi2_3dof_999 = 16.266f;

struct AttitudeFilter {
  RigidBodyState estimate;                   // q^, Pi^
  float P[kFilterStates][kFilterStates];     // covariance of (a, dPi)
  std::uint32_t updates;                     // measurements accepted
  std::uint32_t rejected;                    // measurements gated out
  std::uint32_t steps_since_update;          // propagations since the last accepted measurement
};

struct FilterInnovation {
  Vec3 a;              // the innovation (rad, first order)
  float mahalanobis2;  // a^T S^-1 a; a large value where the error is a half turn
  bool accepted;
};

// Starts the filter at `initial` with P = diag(sigma_attitude^2 I,
// sigma_momentum^2 I). kInvalidArgument for a null filter, kNotFinite for a
// non-finite state or sigma, kNotPositiveDefinite for a sigma <= 0,
// quat_normalize's status for a zero quaternion.
Status filter_init(const RigidBodyState& initial, float sigma_attitude, float sigma_momentum,
                   AttitudeFilter* filter) noexcept;

// Checks the noise figures (finite; sigma and gate > 0, densities >= 0):
// kNotFinite or kInvalidArgument otherwise.
Status check_filter_noise(const FilterNoise& noise) noexcept;

// The transition matrix of one sub-step of length h at (q, Pi) (above),
// row-major. For tests and for callers that propagate covariances of their own.
void filter_transition(const Vec3& pi_body, const Mat3& J_inv, float h,
                       float Phi[kFilterStates][kFilterStates]) noexcept;

// Advances the filter by one frame interval config.dt. kInvalidArgument for
// a null filter or substeps outside [1, kMaxSubsteps]; check_filter_noise's
// status; check_step_rotation's status for the estimate's rate; rk4_step's
// status; kNotFinite if the covariance is no longer finite. On an error the
// filter is unchanged.
Status filter_propagate(const Inertia& inertia, const IntegratorConfig& config, const FilterNoise& noise,
                        AttitudeFilter* filter) noexcept;

// Fuses one measured attitude (the encoder's inertial_R_body) at the
// filter's current time. `innovation` (may be null) receives the innovation
// and whether it was accepted; a rejected measurement returns kOk and
// changes only filter->rejected. kInvalidArgument for a null filter;
// check_filter_noise's status; kNotFinite for a non-finite R_m or result;
// kNotPositiveDefinite if S cannot be inverted. On an error the filter is
// unchanged.
Status filter_update(const Mat3& inertial_R_body_measured, const FilterNoise& noise, AttitudeFilter* filter,
                     FilterInnovation* innovation) noexcept;

}  // namespace rbd
