// Differentiable SO(3) and rigid-body dynamics on LibTorch tensors, batched
// over leading dimensions. The same formulas, conventions and branches as the
// flight runtime (rbd/so3.h, rbd/dynamics.h, docs/numerics.md), written so
// that values *and* gradients stay finite on every branch: each branch is
// evaluated on inputs made safe for it, then torch::where picks one (a NaN in
// an unused branch would otherwise leak into the gradient as 0 * NaN).
#pragma once

#include <torch/types.h>

#include <cstdint>

namespace rbd::trainer {

// Hamilton product p (x) q of (..., 4) quaternions [w, x, y, z].
torch::Tensor quat_mul(const torch::Tensor& p, const torch::Tensor& q);

// (..., 3) x (..., 3), the runtime's component formula.
torch::Tensor cross3(const torch::Tensor& a, const torch::Tensor& b);

// The paper's S^2 x S^2 map, (..., 6) -> (..., 3, 3):
//   e1 = u/|u|, e2 = normalise(v - (e1.v) e1) (projection applied twice),
//   e3 = e1 x e2, inertial_R_body = [e1 e2 e3] (columns).
torch::Tensor s2s2_to_rotation(const torch::Tensor& z);

// The decoder's input: the first two columns (e1, e2) of R, (..., 3, 3) -> (..., 6).
torch::Tensor rotation_to_s2s2(const torch::Tensor& inertial_R_body);

// log: SO(3) -> R^3, (..., 3, 3) -> (..., 3), theta in [0, pi]:
//   s = vee(R - R^T)/2 = sin(theta) n, c = (tr R - 1)/2 = cos(theta);
//   c >= 0: theta n = s * theta/sin(theta), theta = atan2(|s|, c); below
//           |s| = 1e-5 the factor is its series 1 + |s|^2/6 + 3|s|^4/40
//           (the paper's theta = 0 branch with a gradient);
//   c < 0:  n = largest column of (R + R^T)/2 - c I = (1 - c) n n^T,
//           normalised and signed so that n.s >= 0; sin(theta) = n.s (so no
//           norm of a vanishing s enters), theta = atan2(n.s, c) (theta = pi:
//           the paper's column of R + I).
// No eigen-decomposition.
torch::Tensor so3_log(const torch::Tensor& R);

// omega_body = log(R_t^T R_{t+1}) / dt, (..., 3, 3) x2 -> (..., 3).
torch::Tensor body_angular_velocity(const torch::Tensor& inertial_R_body_t, const torch::Tensor& inertial_R_body_t1,
                                    double dt);

// R(q) for unit quaternions, (..., 4) -> (..., 3, 3) (runtime quat_to_matrix).
torch::Tensor quat_to_matrix(const torch::Tensor& q);

// Shepperd's method, (..., 3, 3) -> (..., 4): the branch of the largest of
// 4w^2 = 1 + tr R, 4x^2 = 1 + 2 R00 - tr R, ... (ties resolved as in the
// runtime), sign so that w >= 0, normalised. The unused branches see their
// square-root argument clamped to >= 1/4 so their gradients stay finite
// (the chosen branch's argument is >= 1 for a rotation).
torch::Tensor shepperd_quaternion(const torch::Tensor& R);

// Omega = J^-1 Pi for (..., 3) momenta and one (3, 3) J^-1.
torch::Tensor angular_velocity_from_momentum(const torch::Tensor& pi_body, const torch::Tensor& J_inv);

// Pi = J Omega for (..., 3) velocities and one (3, 3) J.
torch::Tensor momentum_from_angular_velocity(const torch::Tensor& omega_body, const torch::Tensor& J);

struct RigidBodyTensors {
  torch::Tensor inertial_q_body;  // (..., 4), unit, body -> inertial
  torch::Tensor pi_body;          // (..., 3)
};

// One classical RK4 step of length h on the joint state (q, Pi):
//   q_dot = 1/2 q (x) (0, Omega), Pi_dot = Pi x Omega, Omega = J^-1 Pi,
// then q renormalised (runtime rk4_step).
RigidBodyTensors rk4_step(const RigidBodyTensors& state, const torch::Tensor& J_inv, double h);

// n_steps output steps of dt, each of `substeps` RK4 steps of dt/substeps.
// Returns the states at t = dt .. n_steps dt stacked on a new dimension
// after the batch dimensions: q (..., n, 4), Pi (..., n, 3).
RigidBodyTensors rollout(const RigidBodyTensors& initial, const torch::Tensor& J_inv, double dt,
                         std::int64_t substeps, std::int64_t n_steps);

// Whether the flight runtime integrates the state pi_body (..., 3) under
// J_inv (3, 3) with RK4 sub-steps of h: its bound on the rotation of one
// sub-step, h sqrt(2E ||J^-1||_F) (check_step_rotation, rbd/dynamics.h), is
// at most max_step_rotation (the runtime's kMaxStepRotation, rbd/limits.h).
// A bool tensor (...); a bound that is not finite gives false.
torch::Tensor within_step_rotation(const torch::Tensor& pi_body, const torch::Tensor& J_inv, double h,
                                   double max_step_rotation);

}  // namespace rbd::trainer
