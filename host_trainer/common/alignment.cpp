#include "alignment.h"

#include <Eigen/Eigenvalues>
#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace rbd::host {
namespace {

// argmax over Q in SO(3) of tr(Q^T M) = U diag(1, 1, det(U V^T)) V^T.
Eigen::Matrix3d procrustes_rotation(const Eigen::Matrix3d& M) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0.0 ? -1.0 : 1.0;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

double rotation_angle(const Eigen::Matrix3d& R) {
  const double c = std::clamp(0.5 * (R.trace() - 1.0), -1.0, 1.0);
  const Eigen::Vector3d s(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  return std::atan2(0.5 * s.norm(), c);
}

// The 24 proper rotations of a cube: signed permutation matrices with det +1.
std::vector<Eigen::Matrix3d> cube_rotations() {
  std::vector<Eigen::Matrix3d> out;
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (const auto& p : perms) {
    for (int signs = 0; signs < 8; ++signs) {
      Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
      for (int r = 0; r < 3; ++r) m(r, p[r]) = (signs >> r & 1) ? -1.0 : 1.0;
      if (m.determinant() > 0.0) out.push_back(m);
    }
  }
  return out;
}

}  // namespace

std::array<double, 3> normalized_principal_moments(const Eigen::Matrix3d& J) {
  const Eigen::Matrix3d sym = 0.5 * (J + J.transpose());
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(sym, Eigen::EigenvaluesOnly);
  const Eigen::Vector3d ev = eig.eigenvalues();  // ascending
  if (!(ev(2) > 0.0)) {
    throw std::runtime_error("principal moments: J has no positive eigenvalue");
  }
  return {ev(0) / ev(2), ev(1) / ev(2), 1.0};
}

Eigen::Matrix3d quat_to_matrix_d(const double q[4]) {
  const double w = q[0], x = q[1], y = q[2], z = q[3];
  Eigen::Matrix3d R;
  R << 1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),  //
      2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),   //
      2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y);
  return R;
}

std::vector<double> aligned_angle_errors(const AttitudeAlignment& a, const std::vector<Eigen::Matrix3d>& latent,
                                         const std::vector<Eigen::Matrix3d>& truth) {
  std::vector<double> err(latent.size());
  for (std::size_t i = 0; i < latent.size(); ++i) {
    err[i] = rotation_angle((a.A * truth[i] * a.C.transpose()).transpose() * latent[i]);
  }
  return err;
}

namespace {

// mean, median and max of angle_error_rad.
void summarise(AttitudeAlignment& a) {
  std::vector<double> sorted = a.angle_error_rad;
  std::sort(sorted.begin(), sorted.end());
  double sum = 0.0;
  for (double e : sorted) sum += e;
  a.mean_rad = sum / static_cast<double>(sorted.size());
  a.median_rad = sorted[sorted.size() / 2];
  a.max_rad = sorted.back();
}

// latent_i ~ A truth_i S_i C^T with S_i from `symmetries` (the identity
// alone: the plain alignment), by alternating steps from 24 starting C:
// A and C by orthogonal Procrustes, each S_i the one of least Frobenius
// error, i.e. the largest trace(S^T truth_i^T A^T latent_i C).
AttitudeAlignment align_with(const std::vector<Eigen::Matrix3d>& latent, const std::vector<Eigen::Matrix3d>& truth,
                             const std::vector<Eigen::Matrix3d>& symmetries) {
  if (latent.size() != truth.size() || latent.empty()) {
    throw std::runtime_error("align_attitudes: need equally many (>0) latent and true rotations");
  }
  AttitudeAlignment best;
  std::vector<Eigen::Matrix3d> best_turned;
  double best_cost = std::numeric_limits<double>::infinity();
  std::vector<Eigen::Matrix3d> turned(truth);  // truth_i S_i
  for (const Eigen::Matrix3d& C0 : cube_rotations()) {
    Eigen::Matrix3d A = Eigen::Matrix3d::Identity();
    Eigen::Matrix3d C = C0;
    turned = truth;
    for (int iter = 0; iter < 50; ++iter) {
      Eigen::Matrix3d MA = Eigen::Matrix3d::Zero();
      for (std::size_t i = 0; i < latent.size(); ++i) MA += latent[i] * (turned[i] * C.transpose()).transpose();
      A = procrustes_rotation(MA);
      Eigen::Matrix3d MC = Eigen::Matrix3d::Zero();
      for (std::size_t i = 0; i < latent.size(); ++i) MC += latent[i].transpose() * A * turned[i];
      C = procrustes_rotation(MC);
      if (symmetries.size() < 2) continue;
      for (std::size_t i = 0; i < latent.size(); ++i) {
        const Eigen::Matrix3d M = truth[i].transpose() * A.transpose() * latent[i] * C;
        double best_trace = -std::numeric_limits<double>::infinity();
        for (const Eigen::Matrix3d& S : symmetries) {
          const double tr = (S.transpose() * M).trace();
          if (tr > best_trace) {
            best_trace = tr;
            turned[i] = truth[i] * S;
          }
        }
      }
    }
    double cost = 0.0;
    for (std::size_t i = 0; i < latent.size(); ++i) cost += (latent[i] - A * turned[i] * C.transpose()).squaredNorm();
    if (cost < best_cost) {
      best_cost = cost;
      best.A = A;
      best.C = C;
      best_turned = turned;
    }
  }
  best.angle_error_rad = aligned_angle_errors(best, latent, best_turned);
  summarise(best);
  return best;
}

}  // namespace

AttitudeAlignment align_attitudes(const std::vector<Eigen::Matrix3d>& latent,
                                  const std::vector<Eigen::Matrix3d>& truth) {
  return align_with(latent, truth, {Eigen::Matrix3d::Identity()});
}

AttitudeAlignment align_attitudes_up_to_symmetry(const std::vector<Eigen::Matrix3d>& latent,
                                                 const std::vector<Eigen::Matrix3d>& truth,
                                                 const Eigen::Matrix3d& J_true) {
  const Eigen::Matrix3d P = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(0.5 * (J_true + J_true.transpose())).eigenvectors();
  std::vector<Eigen::Matrix3d> symmetries{Eigen::Matrix3d::Identity()};
  for (int axis = 0; axis < 3; ++axis) {
    Eigen::Vector3d d = -Eigen::Vector3d::Ones();
    d[axis] = 1.0;  // a half turn about principal axis `axis`
    symmetries.push_back(P * d.asDiagonal() * P.transpose());
  }
  return align_with(latent, truth, symmetries);
}

}  // namespace rbd::host
