// Free rigid-body dynamics: closed-form precession, conservation, the
// intermediate-axis (tennis-racket) instability, kinematics conventions,
// RK4's order, and the rollout interface.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <iostream>
#include <limits>
#include <vector>

#include "rbd/dynamics.h"
#include "rbd/so3.h"
#include "test_support.h"

namespace {

using rbd_test::rotation_angle_between;
using rbd_test::to_eigen;
using rbd_test::to_float;

rbd::Inertia diagonal_inertia(float j1, float j2, float j3) {
  rbd::Inertia inertia{};
  const rbd::Mat3 J{{{j1, 0.0f, 0.0f}, {0.0f, j2, 0.0f}, {0.0f, 0.0f, j3}}};
  EXPECT_EQ(rbd::make_inertia(J, &inertia), rbd::Status::kOk);
  return inertia;
}

std::vector<rbd::RigidBodyState> run(const rbd::RigidBodyState& initial, const rbd::Inertia& inertia, float dt,
                                     std::uint32_t substeps, std::uint32_t n) {
  std::vector<rbd::RigidBodyState> out(n);
  EXPECT_EQ(rbd::rollout(initial, inertia, {dt, substeps}, n, out.data(), n), rbd::Status::kOk);
  return out;
}

Eigen::Matrix3d exp_so3(const Eigen::Vector3d& phi) {
  const double theta = phi.norm();
  return theta == 0.0 ? Eigen::Matrix3d::Identity() : Eigen::AngleAxisd(theta, phi / theta).toRotationMatrix();
}

// Axisymmetric body J = diag(I1, I1, I3): with lambda = Pi3 (1/I3 - 1/I1),
//   Pi(t) = exp(-lambda t e3^) Pi0,   R(t) = R0 exp(t Pi0^ / I1) exp(lambda t e3^).
// (Omega = Pi/I1 + lambda e3; the body-frame velocity of the product is
// exp(-lambda t e3^) Pi0 / I1 + lambda e3, which is that Omega.)
TEST(Dynamics, AxisymmetricBodyMatchesClosedFormPrecession) {
  const double I1 = 0.5;
  const double I3 = 1.0;
  const rbd::Inertia inertia = diagonal_inertia(static_cast<float>(I1), static_cast<float>(I1), static_cast<float>(I3));
  const Eigen::Vector3d pi0 = Eigen::Vector3d(30.0, 20.0, 34.64101615).normalized() * 50.0;
  const Eigen::Quaterniond q0 = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d(1, 2, 3).normalized()));
  rbd::RigidBodyState initial{to_float(q0), to_float(pi0)};
  // The closed form starts from exactly the float initial state.
  const Eigen::Vector3d pi0_f = to_eigen(initial.pi_body);
  const Eigen::Matrix3d R0 = rbd_test::to_eigen(initial.inertial_q_body).toRotationMatrix();
  const double lambda = pi0_f.z() * (1.0 / I3 - 1.0 / I1);
  const double dt = 1e-3;
  const auto traj = run(initial, inertia, static_cast<float>(dt), 1, 1000);
  double max_pi_rel = 0.0;
  double max_angle = 0.0;
  for (std::size_t k = 0; k < traj.size(); ++k) {
    const double t = static_cast<double>(k + 1) * dt;
    const Eigen::Vector3d pi_ref = exp_so3(-lambda * t * Eigen::Vector3d::UnitZ()) * pi0_f;
    const Eigen::Matrix3d R_ref = R0 * exp_so3(t * pi0_f / I1) * exp_so3(lambda * t * Eigen::Vector3d::UnitZ());
    max_pi_rel = std::max(max_pi_rel, (to_eigen(traj[k].pi_body) - pi_ref).norm() / 50.0);
    const Eigen::Matrix3d R = rbd_test::to_eigen(traj[k].inertial_q_body).toRotationMatrix();
    max_angle = std::max(max_angle, rotation_angle_between(R, R_ref));
  }
  std::cout << "axisymmetric, 1000 steps: max |Pi - Pi_ref|/|Pi| = " << max_pi_rel
            << ", max attitude error = " << max_angle << " rad (|lambda| = " << std::fabs(lambda)
            << " rad/s, |Omega| ~ " << 50.0 / I1 << " rad/s)\n";
  EXPECT_LT(max_pi_rel, 2e-5);
  EXPECT_LT(max_angle, 1e-4);
  // The body did move a lot: the test is not trivially satisfied.
  EXPECT_GT(std::fabs(lambda), 10.0);
}

TEST(Dynamics, SphericalBodySpinsAtConstantBodyRate) {
  // J = I: Omega is constant and R(t) = R0 exp(t Omega^). A missing 1/2 in
  // q_dot, or Omega applied on the wrong side, fails this at once.
  const rbd::Inertia inertia = diagonal_inertia(1.0f, 1.0f, 1.0f);
  const Eigen::Vector3d omega(3.0, -2.0, 1.0);
  const Eigen::Quaterniond q0(Eigen::AngleAxisd(1.1, Eigen::Vector3d(0.0, 1.0, 1.0).normalized()));
  const rbd::RigidBodyState initial{to_float(q0), to_float(omega)};
  const auto traj = run(initial, inertia, 1e-2f, 1, 100);
  const Eigen::Matrix3d R_ref = q0.toRotationMatrix() * exp_so3(1.0 * omega);
  const Eigen::Matrix3d R = to_eigen(traj.back().inertial_q_body).toRotationMatrix();
  EXPECT_LT(rotation_angle_between(R, R_ref), 1e-5);
}

struct Drift {
  double energy;
  double casimir;
};

Drift max_drift(const rbd::RigidBodyState& initial, const rbd::Inertia& inertia, const std::vector<rbd::RigidBodyState>& traj) {
  const Eigen::Matrix3d J_inv = to_eigen(inertia.J_inv);
  const Eigen::Vector3d p0 = to_eigen(initial.pi_body);
  const double e0 = 0.5 * p0.dot(J_inv * p0);
  Drift d{0.0, 0.0};
  for (const auto& s : traj) {
    const Eigen::Vector3d p = to_eigen(s.pi_body);
    d.energy = std::max(d.energy, std::fabs(0.5 * p.dot(J_inv * p) - e0) / e0);
    d.casimir = std::max(d.casimir, std::fabs(p.norm() - p0.norm()) / p0.norm());
  }
  return d;
}

TEST(Dynamics, TriaxialBodyConservesEnergyAndCasimir) {
  // The uniform 4x2x1 prism, |Pi| = 50, a generic direction; 10,000 steps of 1e-3 s.
  const rbd::Inertia inertia = diagonal_inertia(5.0f / 12.0f, 17.0f / 12.0f, 20.0f / 12.0f);
  const Eigen::Vector3d pi0 = Eigen::Vector3d(0.6, -0.5, 0.62).normalized() * 50.0;
  const rbd::RigidBodyState initial{{1.0f, 0.0f, 0.0f, 0.0f}, to_float(pi0)};
  for (std::uint32_t substeps : {1u, 4u}) {
    const auto traj = run(initial, inertia, 1e-3f, substeps, 10000);
    const Drift d = max_drift(initial, inertia, traj);
    std::cout << "prism, |Pi| = 50, dt = 1e-3, " << substeps << " sub-step(s), 10,000 steps: max relative drift energy "
              << d.energy << ", |Pi| " << d.casimir << "\n";
    EXPECT_LT(d.energy, 1e-5);
    EXPECT_LT(d.casimir, 1e-5);
    // |q| stays 1 (renormalised every step).
    for (const auto& s : traj) {
      ASSERT_NEAR(rbd::quat_norm(s.inertial_q_body), 1.0f, 2e-7f);
    }
  }
}

// Euler's equation integrated in double with a step far below any float
// error: an independent reference for Pi(t).
Eigen::Vector3d reference_pi(const Eigen::Vector3d& pi0, const Eigen::Vector3d& J_diag, double t, int steps) {
  const Eigen::Vector3d J_inv = J_diag.cwiseInverse();
  auto f = [&](const Eigen::Vector3d& p) { return Eigen::Vector3d(p.cross(J_inv.cwiseProduct(p))); };
  Eigen::Vector3d p = pi0;
  const double h = t / steps;
  for (int i = 0; i < steps; ++i) {
    const Eigen::Vector3d k1 = f(p);
    const Eigen::Vector3d k2 = f(p + 0.5 * h * k1);
    const Eigen::Vector3d k3 = f(p + 0.5 * h * k2);
    const Eigen::Vector3d k4 = f(p + h * k3);
    p += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  return p;
}

TEST(Dynamics, Rk4IsFourthOrder) {
  // Halving the step must shrink the error about 16x, a property that any
  // wrong RK4 coefficient destroys. Steps are large (h |Omega| ~ 0.2..0.75,
  // within rollout's kMaxStepRotation) so that truncation error dominates
  // float rounding.
  const Eigen::Vector3d J_diag(1.0, 2.0, 3.0);
  const rbd::Inertia inertia = diagonal_inertia(1.0f, 2.0f, 3.0f);
  const rbd::RigidBodyState initial{{1.0f, 0.0f, 0.0f, 0.0f}, {10.0f, 20.0f, 15.0f}};
  const float dt = 0.05f;
  const std::uint32_t n = 10;
  const Eigen::Vector3d ref =
      reference_pi(to_eigen(initial.pi_body), J_diag, static_cast<double>(n) * static_cast<double>(dt), 100000);
  double errors[3];
  const std::uint32_t substeps[3] = {1, 2, 4};
  for (int i = 0; i < 3; ++i) {
    errors[i] = (to_eigen(run(initial, inertia, dt, substeps[i], n).back().pi_body) - ref).norm();
  }
  const double ratio1 = errors[0] / errors[1];
  const double ratio2 = errors[1] / errors[2];
  std::cout << "RK4 errors " << errors[0] << ", " << errors[1] << ", " << errors[2] << "; ratios when halving h: "
            << ratio1 << ", " << ratio2 << " (expect ~16)\n";
  EXPECT_GT(ratio1, 12.0);
  EXPECT_LT(ratio1, 20.0);
  EXPECT_GT(ratio2, 12.0);
  EXPECT_LT(ratio2, 20.0);
}

TEST(Dynamics, IntermediateAxisFlipsOthersStayPut) {
  // J = diag(1, 2, 3): spins near axes 1 and 3 are stable, near axis 2 the
  // body flips over (Dzhanibekov / tennis-racket effect).
  const rbd::Inertia inertia = diagonal_inertia(1.0f, 2.0f, 3.0f);
  for (int axis = 0; axis < 3; ++axis) {
    Eigen::Vector3d pi0 = Eigen::Vector3d::Constant(0.01);
    pi0[axis] = 1.0;
    pi0 = pi0.normalized() * 50.0;
    const rbd::RigidBodyState initial{{1.0f, 0.0f, 0.0f, 0.0f}, to_float(pi0)};
    const auto traj = run(initial, inertia, 1e-3f, 1, 5000);
    double min_cos = 1.0;
    for (const auto& s : traj) {
      const Eigen::Vector3d p = to_eigen(s.pi_body);
      min_cos = std::min(min_cos, p[axis] / p.norm());
    }
    std::cout << "spin about axis " << axis + 1 << ": min Pi_axis/|Pi| over 5 s = " << min_cos << "\n";
    if (axis == 1) {
      EXPECT_LT(min_cos, -0.99) << "the intermediate axis must flip";
    } else {
      EXPECT_GT(min_cos, 0.99) << "a spin about axis " << axis + 1 << " must stay put";
    }
  }
}

TEST(Dynamics, TwoFrameVelocityIsConsistentWithTheIntegrator) {
  // Omega estimated from two consecutive rolled-out attitudes approximates
  // J^-1 Pi at the midpoint (to O(dt^2)).
  const rbd::Inertia inertia = diagonal_inertia(0.33f, 0.5f, 1.0f);
  const rbd::RigidBodyState initial{{0.5f, 0.5f, 0.5f, 0.5f}, {20.0f, 30.0f, -33.0f}};
  const auto traj = run(initial, inertia, 1e-3f, 1, 3);
  rbd::Vec3 omega{};
  ASSERT_EQ(rbd::body_angular_velocity(rbd::quat_to_matrix(traj[0].inertial_q_body),
                                       rbd::quat_to_matrix(traj[1].inertial_q_body), 1e-3f, &omega),
            rbd::Status::kOk);
  const Eigen::Vector3d mid = 0.5 * (to_eigen(traj[0].pi_body) + to_eigen(traj[1].pi_body));
  const Eigen::Vector3d omega_ref = to_eigen(inertia.J_inv) * mid;
  EXPECT_LT((to_eigen(omega) - omega_ref).norm() / omega_ref.norm(), 1e-3);
}

TEST(Dynamics, LiePoissonRhsAndInvariantsMatchFormulae) {
  const rbd::Mat3 J_inv{{{2.0f, 0.1f, 0.0f}, {0.1f, 1.0f, 0.2f}, {0.0f, 0.2f, 0.5f}}};
  const rbd::Vec3 pi{1.0f, -2.0f, 3.0f};
  const Eigen::Vector3d p = to_eigen(pi);
  const Eigen::Vector3d ref = p.cross(to_eigen(J_inv) * p);
  EXPECT_LT((to_eigen(rbd::lie_poisson_rhs(pi, J_inv)) - ref).norm(), 1e-5);
  EXPECT_NEAR(rbd::kinetic_energy(pi, J_inv), 0.5 * p.dot(to_eigen(J_inv) * p), 1e-5);
  EXPECT_NEAR(rbd::casimir_norm(pi), p.norm(), 1e-6);
  // Pi . Pi_dot = 0 and Omega . Pi_dot = 0: the two invariants of the flow.
  EXPECT_NEAR(ref.dot(p), 0.0, 1e-5);
}

TEST(Rollout, WritesExactlyTheRequestedStates) {
  const rbd::Inertia inertia = diagonal_inertia(1.0f, 2.0f, 3.0f);
  const rbd::RigidBodyState initial{{1.0f, 0.0f, 0.0f, 0.0f}, {1.0f, 2.0f, 3.0f}};
  const rbd::RigidBodyState sentinel{{7.0f, 7.0f, 7.0f, 7.0f}, {7.0f, 7.0f, 7.0f}};
  std::vector<rbd::RigidBodyState> out(6, sentinel);
  ASSERT_EQ(rbd::rollout(initial, inertia, {1e-3f, 2}, 4, out.data(), 6), rbd::Status::kOk);
  // out[0] is the state after one output step (two RK4 sub-steps of dt/2).
  rbd::RigidBodyState a{};
  rbd::RigidBodyState b{};
  ASSERT_EQ(rbd::rk4_step(initial, inertia.J_inv, 1e-3f / 2.0f, &a), rbd::Status::kOk);
  ASSERT_EQ(rbd::rk4_step(a, inertia.J_inv, 1e-3f / 2.0f, &b), rbd::Status::kOk);
  EXPECT_EQ(out[0].pi_body.x, b.pi_body.x);
  EXPECT_EQ(out[0].inertial_q_body.z, b.inertial_q_body.z);
  EXPECT_EQ(out[4].pi_body.x, 7.0f);  // nothing past n_steps
  EXPECT_EQ(out[5].inertial_q_body.w, 7.0f);
}

TEST(Rollout, RejectsBadArgumentsWithoutWriting) {
  const rbd::Inertia inertia = diagonal_inertia(1.0f, 2.0f, 3.0f);
  const rbd::RigidBodyState initial{{1.0f, 0.0f, 0.0f, 0.0f}, {1.0f, 2.0f, 3.0f}};
  const rbd::RigidBodyState sentinel{{7.0f, 7.0f, 7.0f, 7.0f}, {7.0f, 7.0f, 7.0f}};
  std::vector<rbd::RigidBodyState> out(4, sentinel);
  EXPECT_EQ(rbd::rollout(initial, inertia, {1e-3f, 1}, 5, out.data(), 4), rbd::Status::kBufferTooSmall);
  EXPECT_EQ(rbd::rollout(initial, inertia, {1e-3f, 1}, 0, out.data(), 4), rbd::Status::kInvalidArgument);
  EXPECT_EQ(rbd::rollout(initial, inertia, {1e-3f, 0}, 2, out.data(), 4), rbd::Status::kInvalidArgument);
  EXPECT_EQ(rbd::rollout(initial, inertia, {1e-3f, 5000}, 2, out.data(), 4), rbd::Status::kInvalidArgument);
  EXPECT_EQ(rbd::rollout(initial, inertia, {0.0f, 1}, 2, out.data(), 4), rbd::Status::kNonPositiveTimeStep);
  EXPECT_EQ(rbd::rollout(initial, inertia, {1e-3f, 1}, 2, nullptr, 4), rbd::Status::kInvalidArgument);
  rbd::RigidBodyState nan_state = initial;
  nan_state.pi_body.y = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(rbd::rollout(nan_state, inertia, {1e-3f, 1}, 2, out.data(), 4), rbd::Status::kNotFinite);
  rbd::RigidBodyState zero_q = initial;
  zero_q.inertial_q_body = {0.0f, 0.0f, 0.0f, 0.0f};
  EXPECT_EQ(rbd::rollout(zero_q, inertia, {1e-3f, 1}, 2, out.data(), 4), rbd::Status::kZeroNorm);
  for (const auto& s : out) {
    EXPECT_EQ(s.pi_body.x, 7.0f);
  }
  // A blow-up (huge momentum, huge step) is a status, not Inf in the output:
  // refused before the first step, and not_finite where the bound itself overflows.
  const rbd::RigidBodyState huge{{1.0f, 0.0f, 0.0f, 0.0f}, {3e18f, -2e18f, 1e18f}};
  EXPECT_EQ(rbd::rollout(huge, inertia, {10.0f, 1}, 4, out.data(), 4), rbd::Status::kRateOutOfRange);
  const rbd::RigidBodyState overflowing{{1.0f, 0.0f, 0.0f, 0.0f}, {3e30f, -2e30f, 1e30f}};
  EXPECT_EQ(rbd::rollout(overflowing, inertia, {10.0f, 1}, 4, out.data(), 4), rbd::Status::kNotFinite);
  for (const auto& s : out) {
    EXPECT_EQ(s.pi_body.x, 7.0f);
  }
}

// J = diag(1, 2, 3): ||J^-1||_F = sqrt(1 + 1/4 + 1/9) = 1.1667. Pi along
// the first axis (2E = Pi^2): h sqrt(2E ||J^-1||_F) = kMaxStepRotation =
// 1.5 rad at |Pi| = 1389 with h = 1 ms; along the second (2E = Pi^2 / 2) at
// |Pi| = 1964. Two sub-steps per frame double the rate allowed.
TEST(Rollout, RefusesRatesBeyondTheStableStep) {
  const rbd::Inertia inertia = diagonal_inertia(1.0f, 2.0f, 3.0f);
  const rbd::RigidBodyState sentinel{{7.0f, 7.0f, 7.0f, 7.0f}, {7.0f, 7.0f, 7.0f}};
  std::vector<rbd::RigidBodyState> out(3, sentinel);
  const rbd::RigidBodyState fast{{1.0f, 0.0f, 0.0f, 0.0f}, {0.0f, 1900.0f, 0.0f}};
  const rbd::RigidBodyState too_fast{{1.0f, 0.0f, 0.0f, 0.0f}, {1420.0f, 0.0f, 0.0f}};
  EXPECT_EQ(rbd::check_step_rotation(fast.pi_body, inertia.J_inv, 1e-3f), rbd::Status::kOk);
  EXPECT_EQ(rbd::check_step_rotation(too_fast.pi_body, inertia.J_inv, 1e-3f), rbd::Status::kRateOutOfRange);
  EXPECT_EQ(rbd::rollout(too_fast, inertia, {1e-3f, 1}, 3, out.data(), 3), rbd::Status::kRateOutOfRange);
  for (const auto& s : out) {
    EXPECT_EQ(s.pi_body.x, 7.0f);  // nothing written
  }
  EXPECT_EQ(rbd::rollout(fast, inertia, {1e-3f, 1}, 3, out.data(), 3), rbd::Status::kOk);
  EXPECT_EQ(rbd::rollout(too_fast, inertia, {1e-3f, 2}, 3, out.data(), 3), rbd::Status::kOk);
  EXPECT_NEAR(rbd::casimir_norm(out[2].pi_body), 1420.0f, 0.01f);
}

}  // namespace
