#include "rbd/dynamics.h"

#include "rbd/detmath.h"
#include "rbd/limits.h"
#include "rbd/so3.h"

namespace rbd {
namespace {

bool finite_state(const RigidBodyState& s) noexcept {
  const Quat& q = s.inertial_q_body;
  const Vec3& p = s.pi_body;
  return detmath::is_finite(q.w) && detmath::is_finite(q.x) && detmath::is_finite(q.y) &&
         detmath::is_finite(q.z) && detmath::is_finite(p.x) && detmath::is_finite(p.y) &&
         detmath::is_finite(p.z);
}

float abs_value(float x) noexcept { return x < 0.0f ? -x : x; }

// Time derivative of the joint state (q, Pi).
struct StateRate {
  Quat q_dot;
  Vec3 pi_dot;
};

StateRate state_rate(const Quat& q, const Vec3& pi_body, const Mat3& J_inv) noexcept {
  const Vec3 omega = matvec(J_inv, pi_body);
  const Quat half_omega{0.0f, 0.5f * omega.x, 0.5f * omega.y, 0.5f * omega.z};
  return {quat_mul(q, half_omega), cross(pi_body, omega)};
}

Quat quat_axpy(const Quat& q, float a, const Quat& d) noexcept {
  return {q.w + a * d.w, q.x + a * d.x, q.y + a * d.y, q.z + a * d.z};
}

// (k1 + 2 k2 + 2 k3 + k4), in this order.
float rk4_sum(float k1, float k2, float k3, float k4) noexcept { return ((k1 + 2.0f * k2) + 2.0f * k3) + k4; }

}  // namespace

Status make_inertia(const Mat3& J, Inertia* inertia) noexcept {
  if (inertia == nullptr) {
    return Status::kInvalidArgument;
  }
  float max_abs = 0.0f;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      if (!detmath::is_finite(J.m[r][c])) {
        return Status::kNotFinite;
      }
      const float a = abs_value(J.m[r][c]);
      max_abs = a > max_abs ? a : max_abs;
    }
  }
  if (!(max_abs > 0.0f)) {
    return Status::kNotPositiveDefinite;
  }
  const float sym_tol = 1e-6f * max_abs;
  if (abs_value(J.m[0][1] - J.m[1][0]) > sym_tol || abs_value(J.m[0][2] - J.m[2][0]) > sym_tol ||
      abs_value(J.m[1][2] - J.m[2][1]) > sym_tol) {
    return Status::kNotPositiveDefinite;
  }
  // Cholesky pivots of the symmetric part: all must be clearly positive.
  const float a = J.m[0][0];
  const float b = 0.5f * (J.m[0][1] + J.m[1][0]);
  const float c = 0.5f * (J.m[0][2] + J.m[2][0]);
  const float d = J.m[1][1];
  const float e = 0.5f * (J.m[1][2] + J.m[2][1]);
  const float f = J.m[2][2];
  const float pivot_tol = 1e-12f * max_abs;
  if (!(a > pivot_tol)) {
    return Status::kNotPositiveDefinite;
  }
  const float l10 = b / a;
  const float l20 = c / a;
  const float p1 = d - l10 * b;
  if (!(p1 > pivot_tol)) {
    return Status::kNotPositiveDefinite;
  }
  const float l21 = (e - l20 * b) / p1;
  const float p2 = (f - l20 * c) - l21 * (e - l20 * b);
  if (!(p2 > pivot_tol)) {
    return Status::kNotPositiveDefinite;
  }
  // Inverse of the symmetric matrix [[a b c][b d e][c e f]] by the adjugate.
  const float A00 = d * f - e * e;
  const float A01 = c * e - b * f;
  const float A02 = b * e - c * d;
  const float A11 = a * f - c * c;
  const float A12 = b * c - a * e;
  const float A22 = a * d - b * b;
  const float det = (a * A00 + b * A01) + c * A02;
  if (!(det > 0.0f)) {
    return Status::kNotPositiveDefinite;
  }
  inertia->J = {{{a, b, c}, {b, d, e}, {c, e, f}}};
  inertia->J_inv = {{{A00 / det, A01 / det, A02 / det}, {A01 / det, A11 / det, A12 / det}, {A02 / det, A12 / det, A22 / det}}};
  return Status::kOk;
}

Vec3 lie_poisson_rhs(const Vec3& pi_body, const Mat3& J_inv) noexcept {
  return cross(pi_body, matvec(J_inv, pi_body));
}

Vec3 body_angular_velocity_from_momentum(const Vec3& pi_body, const Mat3& J_inv) noexcept {
  return matvec(J_inv, pi_body);
}

Vec3 body_momentum_from_angular_velocity(const Vec3& omega_body, const Mat3& J) noexcept {
  return matvec(J, omega_body);
}

float kinetic_energy(const Vec3& pi_body, const Mat3& J_inv) noexcept {
  return 0.5f * dot(pi_body, matvec(J_inv, pi_body));
}

float casimir_norm(const Vec3& pi_body) noexcept { return norm(pi_body); }

Status rk4_step(const RigidBodyState& state, const Mat3& J_inv, float h, RigidBodyState* next) noexcept {
  if (next == nullptr) {
    return Status::kInvalidArgument;
  }
  if (!detmath::is_finite(h) || !(h > 0.0f)) {
    return Status::kNonPositiveTimeStep;
  }
  if (!finite_state(state)) {
    return Status::kNotFinite;
  }
  const Quat& q0 = state.inertial_q_body;
  const Vec3& p0 = state.pi_body;
  const float half_h = 0.5f * h;

  const StateRate k1 = state_rate(q0, p0, J_inv);
  const StateRate k2 = state_rate(quat_axpy(q0, half_h, k1.q_dot), add(p0, scale(k1.pi_dot, half_h)), J_inv);
  const StateRate k3 = state_rate(quat_axpy(q0, half_h, k2.q_dot), add(p0, scale(k2.pi_dot, half_h)), J_inv);
  const StateRate k4 = state_rate(quat_axpy(q0, h, k3.q_dot), add(p0, scale(k3.pi_dot, h)), J_inv);

  const float h6 = h / 6.0f;
  const Quat q1{q0.w + h6 * rk4_sum(k1.q_dot.w, k2.q_dot.w, k3.q_dot.w, k4.q_dot.w),
                q0.x + h6 * rk4_sum(k1.q_dot.x, k2.q_dot.x, k3.q_dot.x, k4.q_dot.x),
                q0.y + h6 * rk4_sum(k1.q_dot.y, k2.q_dot.y, k3.q_dot.y, k4.q_dot.y),
                q0.z + h6 * rk4_sum(k1.q_dot.z, k2.q_dot.z, k3.q_dot.z, k4.q_dot.z)};
  const Vec3 p1{p0.x + h6 * rk4_sum(k1.pi_dot.x, k2.pi_dot.x, k3.pi_dot.x, k4.pi_dot.x),
                p0.y + h6 * rk4_sum(k1.pi_dot.y, k2.pi_dot.y, k3.pi_dot.y, k4.pi_dot.y),
                p0.z + h6 * rk4_sum(k1.pi_dot.z, k2.pi_dot.z, k3.pi_dot.z, k4.pi_dot.z)};

  RigidBodyState result{};
  const Status st = quat_normalize(q1, &result.inertial_q_body);
  if (!ok(st)) {
    return st;
  }
  result.pi_body = p1;
  if (!finite_state(result)) {
    return Status::kNotFinite;
  }
  *next = result;
  return Status::kOk;
}

Status check_step_rotation(const Vec3& pi_body, const Mat3& J_inv, float h) noexcept {
  float frobenius_sq = 0.0f;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      frobenius_sq += J_inv.m[r][c] * J_inv.m[r][c];
    }
  }
  // |omega|^2 = Pi^T J^-2 Pi <= ||J^-1||_2 Pi^T J^-1 Pi, and the flow conserves the energy.
  const float twice_energy = 2.0f * kinetic_energy(pi_body, J_inv);
  const float omega_sq_bound = (twice_energy > 0.0f ? twice_energy : 0.0f) * detmath::sqrt(frobenius_sq);
  const float bound = h * detmath::sqrt(omega_sq_bound);
  if (!detmath::is_finite(bound)) {
    return Status::kNotFinite;
  }
  return bound > kMaxStepRotation ? Status::kRateOutOfRange : Status::kOk;
}

Status rollout(const RigidBodyState& initial, const Inertia& inertia, const IntegratorConfig& config,
               std::uint32_t n_steps, RigidBodyState* out, std::uint32_t out_capacity) noexcept {
  if (out == nullptr || n_steps == 0u || n_steps > kMaxRolloutSteps || config.substeps == 0u ||
      config.substeps > kMaxSubsteps) {
    return Status::kInvalidArgument;
  }
  if (out_capacity < n_steps) {
    return Status::kBufferTooSmall;
  }
  if (!detmath::is_finite(config.dt) || !(config.dt > 0.0f)) {
    return Status::kNonPositiveTimeStep;
  }
  const float h = config.dt / static_cast<float>(config.substeps);
  const Status bounded = check_step_rotation(initial.pi_body, inertia.J_inv, h);
  if (!ok(bounded)) {
    return bounded;
  }
  RigidBodyState state = initial;
  for (std::uint32_t i = 0; i < n_steps; ++i) {
    for (std::uint32_t k = 0; k < config.substeps; ++k) {
      const Status st = rk4_step(state, inertia.J_inv, h, &state);
      if (!ok(st)) {
        return st;
      }
    }
    out[i] = state;
  }
  return Status::kOk;
}

}  // namespace rbd
