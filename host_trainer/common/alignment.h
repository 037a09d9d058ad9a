// Comparing what the model learned with the truth, in double precision:
// normalised principal moments of a moment-of-inertia tensor, and the
// attitude error of latent rotations after removing the fixed frame changes
// that the images cannot determine.
#pragma once

#include <Eigen/Core>

#include <array>
#include <vector>

namespace rbd::host {

// Eigenvalues of the symmetric part of J, ascending, divided by the largest.
// Invariant under J -> s C^T J C, so a learned J compares with the true one
// whatever its scale and body frame.
std::array<double, 3> normalized_principal_moments(const Eigen::Matrix3d& J);

struct AttitudeAlignment {
  Eigen::Matrix3d A = Eigen::Matrix3d::Identity();  // inertial (camera) side
  Eigen::Matrix3d C = Eigen::Matrix3d::Identity();  // body side
  std::vector<double> angle_error_rad;              // per pair, after alignment
  double mean_rad = 0.0, median_rad = 0.0, max_rad = 0.0;
};

// Least-squares fixed rotations A, C with latent_i ~ A truth_i C^T (Frobenius
// norm), by alternating orthogonal Procrustes steps (SVD) from 24 starting
// C (the rotations of a cube), keeping the best. A is the freedom of the
// inertial (camera) frame, C that of the body frame (J_latent = C J C^T).
// angle_error_rad[i] = angle of (A truth_i C^T)^T latent_i.
AttitudeAlignment align_attitudes(const std::vector<Eigen::Matrix3d>& latent,
                                  const std::vector<Eigen::Matrix3d>& truth);

// As align_attitudes, but each pair may take its true attitude turned by a
// symmetry of torque-free motion under J_true: truth_i S_i with S_i the
// identity or a half turn about one of J_true's principal axes. Torque-free
// motion maps to torque-free motion under R -> R S, so the dynamics cannot
// tell such latents apart, and a latent whose S changes between regions of
// SO(3) is right up to those switches: this figure is small for it, the
// plain one is not. The S_i are a third step of align_attitudes' alternation
// (each the one of least Frobenius error), from the same 24 starts.
AttitudeAlignment align_attitudes_up_to_symmetry(const std::vector<Eigen::Matrix3d>& latent,
                                                 const std::vector<Eigen::Matrix3d>& truth,
                                                 const Eigen::Matrix3d& J_true);

// Angle error of each pair under a given alignment.
std::vector<double> aligned_angle_errors(const AttitudeAlignment& alignment, const std::vector<Eigen::Matrix3d>& latent,
                                         const std::vector<Eigen::Matrix3d>& truth);

// R(q) for a unit quaternion [w, x, y, z] (docs/numerics.md), in double.
Eigen::Matrix3d quat_to_matrix_d(const double q[4]);

}  // namespace rbd::host
