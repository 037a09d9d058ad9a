// Free rigid-body rotation: the Lie-Poisson (Euler) equations with the
// quaternion kinematics, integrated by fixed-step classical RK4.
//
//   Pi_dot = Pi x J^-1 Pi                (Lie-Poisson, body angular momentum)
//   q_dot  = 1/2 q (x) (0, Omega),  Omega = J^-1 Pi   (Hamilton, body -> inertial)
//
// RK4 advances the joint state (q, Pi): every stage evaluates both equations
// at the same intermediate state, so the attitude sees the angular velocity
// of that stage, not a value frozen over the step. q is renormalised after
// each (sub-)step.
#pragma once

#include <cstdint>

#include "rbd/linalg.h"
#include "rbd/status.h"

namespace rbd {

// A moment-of-inertia tensor and its inverse, checked once so that the hot
// path needs no checks.
struct Inertia {
  Mat3 J;
  Mat3 J_inv;
};

// Checks that J is finite, symmetric (|J_ij - J_ji| <= 1e-6 max|J|) and
// positive definite (Cholesky pivots > 1e-12 max|J|), and computes J^-1 by
// the adjugate. kNotFinite or kNotPositiveDefinite otherwise.
Status make_inertia(const Mat3& J, Inertia* inertia) noexcept;

struct RigidBodyState {
  Quat inertial_q_body;  // unit quaternion, body -> inertial
  Vec3 pi_body;          // body angular momentum Pi = J Omega
};

struct IntegratorConfig {
  float dt;                 // output step (s), > 0
  std::uint32_t substeps;   // RK4 steps of dt / substeps per output step, 1..kMaxSubsteps
};

// Pi x J^-1 Pi.
Vec3 lie_poisson_rhs(const Vec3& pi_body, const Mat3& J_inv) noexcept;

// Omega = J^-1 Pi.
Vec3 body_angular_velocity_from_momentum(const Vec3& pi_body, const Mat3& J_inv) noexcept;

// Pi = J Omega.
Vec3 body_momentum_from_angular_velocity(const Vec3& omega_body, const Mat3& J) noexcept;

// Kinetic energy, the reduced Hamiltonian h(Pi) = 1/2 Pi . J^-1 Pi.
float kinetic_energy(const Vec3& pi_body, const Mat3& J_inv) noexcept;

// |Pi|, the Casimir of the Lie-Poisson bracket (conserved by the exact flow).
float casimir_norm(const Vec3& pi_body) noexcept;

// One classical RK4 step of length h on (q, Pi), then q renormalised.
// kNonPositiveTimeStep if h <= 0, kNotFinite if the input or the result is
// not finite, kZeroNorm if q is (numerically) zero.
Status rk4_step(const RigidBodyState& state, const Mat3& J_inv, float h, RigidBodyState* next) noexcept;

// A bound on the body's rotation in one sub-step of length h along the whole
// exact orbit from pi_body: |omega|^2 = Pi^T J^-2 Pi <= ||J^-1||_2 Pi^T J^-1 Pi
// <= ||J^-1||_F 2E, and the flow conserves the kinetic energy E, so
// h sqrt(2E ||J^-1||_F) >= h |omega| at every time. kRateOutOfRange above
// kMaxStepRotation, kNotFinite if the bound is not finite.
Status check_step_rotation(const Vec3& pi_body, const Mat3& J_inv, float h) noexcept;

// Rolls the state forward n_steps output steps of config.dt, each made of
// config.substeps RK4 steps of h = dt / substeps. out[i] is the state at
// t = (i + 1) dt, for i = 0 .. n_steps - 1; the initial state is not
// written. out must hold out_capacity states; nothing is written past
// n_steps. kBufferTooSmall if out_capacity < n_steps; kInvalidArgument if
// n_steps is 0 or above kMaxRolloutSteps, or substeps is 0 or above
// kMaxSubsteps; check_step_rotation's status for the initial momentum
// (nothing written); otherwise the first failing step's status (the states
// before it stay written).
Status rollout(const RigidBodyState& initial, const Inertia& inertia, const IntegratorConfig& config,
               std::uint32_t n_steps, RigidBodyState* out, std::uint32_t out_capacity) noexcept;

}  // namespace rbd
