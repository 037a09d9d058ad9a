#include "so3_torch.h"

#include <ATen/ATen.h>

#include <vector>

namespace rbd::trainer {
namespace {

using torch::Tensor;

Tensor comp(const Tensor& a, std::int64_t i) { return a.select(-1, i); }
Tensor entry(const Tensor& R, std::int64_t r, std::int64_t c) { return R.select(-2, r).select(-1, c); }

// ((x^2 + y^2) + z^2) along the last dimension, keepdim.
Tensor sum_sq3(const Tensor& a) {
  return (comp(a, 0) * comp(a, 0) + comp(a, 1) * comp(a, 1) + comp(a, 2) * comp(a, 2)).unsqueeze(-1);
}

Tensor dot3(const Tensor& a, const Tensor& b) {
  return (comp(a, 0) * comp(b, 0) + comp(a, 1) * comp(b, 1) + comp(a, 2) * comp(b, 2)).unsqueeze(-1);
}

// |a| with the square root's argument clamped at 1e-24 (the runtime's zero
// threshold), so the gradient at a = 0 is 0 instead of NaN.
Tensor safe_norm3(const Tensor& a) { return sum_sq3(a).clamp_min(1e-24).sqrt(); }

}  // namespace

Tensor quat_mul(const Tensor& p, const Tensor& q) {
  const Tensor pw = comp(p, 0), px = comp(p, 1), py = comp(p, 2), pz = comp(p, 3);
  const Tensor qw = comp(q, 0), qx = comp(q, 1), qy = comp(q, 2), qz = comp(q, 3);
  return torch::stack({pw * qw - px * qx - py * qy - pz * qz, pw * qx + px * qw + py * qz - pz * qy,
                       pw * qy - px * qz + py * qw + pz * qx, pw * qz + px * qy - py * qx + pz * qw},
                      -1);
}

Tensor cross3(const Tensor& a, const Tensor& b) {
  const Tensor ax = comp(a, 0), ay = comp(a, 1), az = comp(a, 2);
  const Tensor bx = comp(b, 0), by = comp(b, 1), bz = comp(b, 2);
  return torch::stack({ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx}, -1);
}

Tensor s2s2_to_rotation(const Tensor& z) {
  TORCH_CHECK(z.size(-1) == 6, "s2s2_to_rotation: last dimension must be 6, got ", z.size(-1));
  const Tensor u = z.narrow(-1, 0, 3);
  const Tensor v = z.narrow(-1, 3, 3);
  const Tensor e1 = u / safe_norm3(u);
  const Tensor v_unit = v / safe_norm3(v);
  Tensor w = v_unit - e1 * dot3(e1, v_unit);
  w = w - e1 * dot3(e1, w);  // second projection ("twice is enough")
  const Tensor e2 = w / safe_norm3(w);
  const Tensor e3 = cross3(e1, e2);
  return torch::stack({e1, e2, e3}, -1);  // e_i are the columns
}

Tensor rotation_to_s2s2(const Tensor& inertial_R_body) {
  return torch::cat({inertial_R_body.select(-1, 0), inertial_R_body.select(-1, 1)}, -1);
}

Tensor so3_log(const Tensor& R) {
  // s = vee(R) = (R21 - R12, R02 - R20, R10 - R01)/2 = sin(theta) n.
  const Tensor s = torch::stack({0.5 * (entry(R, 2, 1) - entry(R, 1, 2)), 0.5 * (entry(R, 0, 2) - entry(R, 2, 0)),
                                 0.5 * (entry(R, 1, 0) - entry(R, 0, 1))},
                                -1);
  const Tensor trace = entry(R, 0, 0) + entry(R, 1, 1) + entry(R, 2, 2);
  const Tensor c = (0.5 * (trace - 1.0)).clamp(-1.0, 1.0).unsqueeze(-1);  // cos(theta)

  // Branch c >= 0 (theta <= pi/2): theta n = s * theta / sin(theta).
  const Tensor s2 = sum_sq3(s);
  const Tensor tiny = s2 < 1e-10;  // |s| < 1e-5
  const Tensor sin_safe = torch::where(tiny, torch::ones_like(s2), s2).sqrt();
  const Tensor factor = torch::where(tiny, 1.0 + s2 / 6.0 + 0.075 * s2 * s2, torch::atan2(sin_safe, c) / sin_safe);
  const Tensor near_zero_branch = s * factor;

  // Branch c < 0 (pi/2 < theta <= pi): axis from (R + R^T)/2 - c I.
  std::vector<Tensor> rows;
  for (std::int64_t r = 0; r < 3; ++r) {
    std::vector<Tensor> cols;
    for (std::int64_t k = 0; k < 3; ++k) {
      Tensor m = 0.5 * (entry(R, r, k) + entry(R, k, r));
      if (r == k) {
        m = m - c.squeeze(-1);
      }
      cols.push_back(m);
    }
    rows.push_back(torch::stack(cols, -1));
  }
  const Tensor M = torch::stack(rows, -2);
  // Largest diagonal entry, ties as in the runtime (k = 0; > moves on).
  const Tensor m00 = entry(M, 0, 0), m11 = entry(M, 1, 1), m22 = entry(M, 2, 2);
  const Tensor pick1 = m11 > m00;
  const Tensor mkk = torch::where(pick1, m11, m00);
  const Tensor pick2 = m22 > mkk;
  const Tensor column = torch::where(pick2.unsqueeze(-1), M.select(-1, 2),
                                     torch::where(pick1.unsqueeze(-1), M.select(-1, 1), M.select(-1, 0)));
  Tensor n = column / safe_norm3(column);
  n = torch::where(dot3(n, s) < 0.0, -n, n);
  const Tensor sin_theta = dot3(n, s);  // >= 0 by the sign choice
  const Tensor near_pi_branch = n * torch::atan2(sin_theta, c);

  return torch::where(c >= 0.0, near_zero_branch, near_pi_branch);
}

Tensor body_angular_velocity(const Tensor& inertial_R_body_t, const Tensor& inertial_R_body_t1, double dt) {
  TORCH_CHECK(dt > 0.0, "body_angular_velocity: dt must be > 0, got ", dt);
  // body_t_R_body_t1 = R_t^T R_{t+1}: the increment in the body frame at t.
  const Tensor body_t_R_body_t1 = torch::matmul(inertial_R_body_t.transpose(-1, -2), inertial_R_body_t1);
  return so3_log(body_t_R_body_t1) / dt;
}

Tensor quat_to_matrix(const Tensor& q) {
  const Tensor w = comp(q, 0), x = comp(q, 1), y = comp(q, 2), z = comp(q, 3);
  const Tensor xx = x * x, yy = y * y, zz = z * z;
  const Tensor xy = x * y, xz = x * z, yz = y * z;
  const Tensor wx = w * x, wy = w * y, wz = w * z;
  const Tensor row0 = torch::stack({1.0 - 2.0 * (yy + zz), 2.0 * (xy - wz), 2.0 * (xz + wy)}, -1);
  const Tensor row1 = torch::stack({2.0 * (xy + wz), 1.0 - 2.0 * (xx + zz), 2.0 * (yz - wx)}, -1);
  const Tensor row2 = torch::stack({2.0 * (xz - wy), 2.0 * (yz + wx), 1.0 - 2.0 * (xx + yy)}, -1);
  return torch::stack({row0, row1, row2}, -2);
}

Tensor shepperd_quaternion(const Tensor& R) {
  const Tensor r00 = entry(R, 0, 0), r11 = entry(R, 1, 1), r22 = entry(R, 2, 2);
  const Tensor r01 = entry(R, 0, 1), r10 = entry(R, 1, 0);
  const Tensor r02 = entry(R, 0, 2), r20 = entry(R, 2, 0);
  const Tensor r12 = entry(R, 1, 2), r21 = entry(R, 2, 1);
  const Tensor tr = r00 + r11 + r22;
  const Tensor use_w = (tr >= r00) & (tr >= r11) & (tr >= r22);
  const Tensor use_x = (r00 >= r11) & (r00 >= r22);
  const Tensor use_y = r11 >= r22;

  const Tensor w4 = 2.0 * (1.0 + tr).clamp_min(0.25).sqrt();              // 4w
  const Tensor x4 = 2.0 * (((1.0 + r00) - r11) - r22).clamp_min(0.25).sqrt();  // 4x
  const Tensor y4 = 2.0 * (((1.0 - r00) + r11) - r22).clamp_min(0.25).sqrt();  // 4y
  const Tensor z4 = 2.0 * (((1.0 - r00) - r11) + r22).clamp_min(0.25).sqrt();  // 4z
  const Tensor qw = torch::stack({0.25 * w4, (r21 - r12) / w4, (r02 - r20) / w4, (r10 - r01) / w4}, -1);
  const Tensor qx = torch::stack({(r21 - r12) / x4, 0.25 * x4, (r01 + r10) / x4, (r02 + r20) / x4}, -1);
  const Tensor qy = torch::stack({(r02 - r20) / y4, (r01 + r10) / y4, 0.25 * y4, (r12 + r21) / y4}, -1);
  const Tensor qz = torch::stack({(r10 - r01) / z4, (r02 + r20) / z4, (r12 + r21) / z4, 0.25 * z4}, -1);
  Tensor q = torch::where(use_w.unsqueeze(-1), qw,
                          torch::where(use_x.unsqueeze(-1), qx, torch::where(use_y.unsqueeze(-1), qy, qz)));
  q = torch::where((comp(q, 0) < 0.0).unsqueeze(-1), -q, q);
  return q / q.pow(2).sum(-1, true).clamp_min(1e-24).sqrt();
}

Tensor angular_velocity_from_momentum(const Tensor& pi_body, const Tensor& J_inv) {
  return torch::matmul(pi_body, J_inv.transpose(0, 1));
}

Tensor momentum_from_angular_velocity(const Tensor& omega_body, const Tensor& J) {
  return torch::matmul(omega_body, J.transpose(0, 1));
}

namespace {

struct StateRate {
  Tensor q_dot;
  Tensor pi_dot;
};

StateRate state_rate(const Tensor& q, const Tensor& pi_body, const Tensor& J_inv) {
  const Tensor omega = angular_velocity_from_momentum(pi_body, J_inv);
  const Tensor half_omega = torch::cat({torch::zeros_like(omega.narrow(-1, 0, 1)), 0.5 * omega}, -1);
  return {quat_mul(q, half_omega), cross3(pi_body, omega)};
}

}  // namespace

RigidBodyTensors rk4_step(const RigidBodyTensors& state, const Tensor& J_inv, double h) {
  TORCH_CHECK(h > 0.0, "rk4_step: h must be > 0, got ", h);
  const Tensor& q0 = state.inertial_q_body;
  const Tensor& p0 = state.pi_body;
  const double half_h = 0.5 * h;
  const StateRate k1 = state_rate(q0, p0, J_inv);
  const StateRate k2 = state_rate(q0 + half_h * k1.q_dot, p0 + half_h * k1.pi_dot, J_inv);
  const StateRate k3 = state_rate(q0 + half_h * k2.q_dot, p0 + half_h * k2.pi_dot, J_inv);
  const StateRate k4 = state_rate(q0 + h * k3.q_dot, p0 + h * k3.pi_dot, J_inv);
  const double h6 = h / 6.0;
  const Tensor q1 = q0 + h6 * (((k1.q_dot + 2.0 * k2.q_dot) + 2.0 * k3.q_dot) + k4.q_dot);
  const Tensor p1 = p0 + h6 * (((k1.pi_dot + 2.0 * k2.pi_dot) + 2.0 * k3.pi_dot) + k4.pi_dot);
  return {q1 / q1.pow(2).sum(-1, true).clamp_min(1e-24).sqrt(), p1};
}

RigidBodyTensors rollout(const RigidBodyTensors& initial, const Tensor& J_inv, double dt, std::int64_t substeps,
                         std::int64_t n_steps) {
  TORCH_CHECK(substeps >= 1, "rollout: substeps must be >= 1, got ", substeps);
  TORCH_CHECK(n_steps >= 1, "rollout: n_steps must be >= 1, got ", n_steps);
  const double h = dt / static_cast<double>(substeps);
  RigidBodyTensors state = initial;
  std::vector<Tensor> qs;
  std::vector<Tensor> pis;
  for (std::int64_t i = 0; i < n_steps; ++i) {
    for (std::int64_t k = 0; k < substeps; ++k) {
      state = rk4_step(state, J_inv, h);
    }
    qs.push_back(state.inertial_q_body);
    pis.push_back(state.pi_body);
  }
  const std::int64_t dim = initial.pi_body.dim() - 1;
  return {torch::stack(qs, dim), torch::stack(pis, dim)};
}

Tensor within_step_rotation(const Tensor& pi_body, const Tensor& J_inv, double h, double max_step_rotation) {
  const Tensor twice_energy = (pi_body * at::matmul(pi_body, J_inv.transpose(0, 1))).sum(-1).clamp_min(0.0);
  const Tensor frobenius = J_inv.pow(2).sum().sqrt();
  const Tensor bound = h * (twice_energy * frobenius).sqrt();
  return bound <= max_step_rotation;  // NaN and inf: false
}

}  // namespace rbd::trainer
