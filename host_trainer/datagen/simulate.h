// Ground-truth free rigid-body motion in double precision.
//
// Same equations and conventions as the flight runtime (docs/numerics.md):
//   Pi_dot = Pi x J^-1 Pi,   q_dot = 1/2 q (x) (0, Omega),   Omega = J^-1 Pi,
// integrated by classical RK4 on (q, Pi) with `substeps` steps per stored
// frame (default 100, i.e. h = 1e-5 s at dt = 1e-3 s) and quaternion
// renormalisation after each step. At |Pi| = 50 the relative drift of energy
// and |Pi| stays below 1e-12 over 100 frames (tests/unit/datagen_test.cpp).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

namespace rbd::datagen {

struct TrueState {
  Eigen::Quaterniond inertial_q_body;  // continuous in time (not sign-canonicalised)
  Eigen::Vector3d pi_body;
  Eigen::Vector3d omega_body;
};

// Frames 0..steps (steps + 1 states, frame 0 = the initial state).
std::vector<TrueState> simulate(const Eigen::Quaterniond& q0, const Eigen::Vector3d& pi0, const Eigen::Matrix3d& J,
                                double dt, int steps, int substeps);

double kinetic_energy(const Eigen::Vector3d& pi_body, const Eigen::Matrix3d& J_inv);

}  // namespace rbd::datagen
