// The SO(3) log map and the branches of the paper's Algorithm 1, against
// Eigen's double-precision angle-axis (exp and log) as the reference.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <iostream>
#include <random>

#include "rbd/so3.h"
#include "test_support.h"

namespace {

using rbd_test::random_quaternion;
using rbd_test::random_unit_vector;
using rbd_test::to_eigen;
using rbd_test::to_float;

Eigen::Matrix3d exp_so3(const Eigen::Vector3d& phi) {
  const double theta = phi.norm();
  if (theta == 0.0) {
    return Eigen::Matrix3d::Identity();
  }
  return Eigen::AngleAxisd(theta, phi / theta).toRotationMatrix();
}

Eigen::Vector3d runtime_log(const Eigen::Matrix3d& R) {
  rbd::Vec3 phi{};
  EXPECT_EQ(rbd::so3_log(to_float(R), &phi), rbd::Status::kOk);
  return to_eigen(phi);
}

TEST(LogMap, InvertsExpOverTheWholeGroup) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> angle(0.0, M_PI);
  double max_log_err = 0.0;
  double max_exp_log_err = 0.0;
  for (int i = 0; i < 20000; ++i) {
    const double theta = angle(rng);
    const Eigen::Vector3d n = random_unit_vector(rng);
    const Eigen::Vector3d phi_ref = theta * n;
    const Eigen::Matrix3d R = exp_so3(phi_ref);
    const Eigen::Vector3d phi = runtime_log(R);
    // log(exp(phi)) = phi ...
    max_log_err = std::max(max_log_err, (phi - phi_ref).norm());
    // ... and exp(log(R)) = R.
    max_exp_log_err = std::max(max_exp_log_err, (exp_so3(phi) - R).cwiseAbs().maxCoeff());
    EXPECT_LE(phi.norm(), M_PI + 1e-6);
  }
  std::cout << "log map: max |log(exp(phi)) - phi| = " << max_log_err
            << ", max |exp(log R) - R| = " << max_exp_log_err << "\n";
  EXPECT_LT(max_log_err, 2e-6);
  EXPECT_LT(max_exp_log_err, 1e-6);
}

TEST(LogMap, AgreesWithEigenOnRandomRotations) {
  std::mt19937_64 rng(12);
  for (int i = 0; i < 10000; ++i) {
    const Eigen::Matrix3d R = random_quaternion(rng).toRotationMatrix();
    const Eigen::AngleAxisd aa(R);
    const Eigen::Vector3d phi = runtime_log(R);
    // Eigen's axis-angle may pick the opposite axis at theta ~ pi; compare the rotations.
    EXPECT_NEAR(phi.norm(), aa.angle(), 2e-6);
    EXPECT_LT((exp_so3(phi) - R).cwiseAbs().maxCoeff(), 1e-6);
  }
}

TEST(LogMap, ThetaZeroIsExactlyZero) {
  // Algorithm 1's theta = 0 branch: identity gives Omega = 0, not NaN.
  rbd::Vec3 phi{1.0f, 1.0f, 1.0f};
  ASSERT_EQ(rbd::so3_log(rbd::identity(), &phi), rbd::Status::kOk);
  EXPECT_EQ(phi.x, 0.0f);
  EXPECT_EQ(phi.y, 0.0f);
  EXPECT_EQ(phi.z, 0.0f);
}

TEST(LogMap, TinyAnglesKeepRelativeAccuracy) {
  std::mt19937_64 rng(13);
  for (double theta : {1e-9, 1e-7, 1e-6, 1e-5, 1e-4, 1e-3, 1e-2}) {
    for (int i = 0; i < 200; ++i) {
      const Eigen::Vector3d phi_ref = theta * random_unit_vector(rng);
      const Eigen::Vector3d phi = runtime_log(exp_so3(phi_ref));
      EXPECT_LT((phi - phi_ref).norm() / theta, 1e-5) << "theta = " << theta;
    }
  }
}

TEST(LogMap, NearPiKeepsAxisAndSign) {
  std::mt19937_64 rng(14);
  for (double gap : {1e-1, 1e-2, 1e-3, 1e-4, 1e-5}) {
    for (int i = 0; i < 500; ++i) {
      const Eigen::Vector3d n = random_unit_vector(rng);
      const Eigen::Vector3d phi_ref = (M_PI - gap) * n;
      const Eigen::Vector3d phi = runtime_log(exp_so3(phi_ref));
      // The sign of the axis is fixed below pi: phi, not -phi.
      EXPECT_LT((phi - phi_ref).norm(), 2e-6 + 0.05 * gap) << "gap = " << gap;
    }
  }
}

TEST(LogMap, ExactlyPiUsesTheColumnOfRPlusI) {
  // Algorithm 1's theta = pi branch: R - R^T = 0 but R != I.
  for (int axis = 0; axis < 3; ++axis) {
    rbd::Mat3 R{{{-1.0f, 0.0f, 0.0f}, {0.0f, -1.0f, 0.0f}, {0.0f, 0.0f, -1.0f}}};
    R.m[axis][axis] = 1.0f;  // rotation by pi about this axis, exactly representable
    rbd::Vec3 phi{};
    ASSERT_EQ(rbd::so3_log(R, &phi), rbd::Status::kOk);
    const Eigen::Vector3d p = to_eigen(phi);
    EXPECT_NEAR(p.norm(), M_PI, 1e-6);
    EXPECT_NEAR(std::fabs(p[axis]), M_PI, 1e-6) << axis;
  }
  // Random axes: R = 2 n n^T - I in double, rounded to float.
  std::mt19937_64 rng(15);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::Vector3d n = random_unit_vector(rng);
    const Eigen::Matrix3d R = 2.0 * n * n.transpose() - Eigen::Matrix3d::Identity();
    const Eigen::Vector3d phi = runtime_log(R);
    EXPECT_NEAR(phi.norm(), M_PI, 1e-6);
    EXPECT_NEAR(std::fabs(phi.normalized().dot(n)), 1.0, 1e-6);
  }
}

TEST(LogMap, ContinuousAcrossTheBranchSwitchAtHalfPi) {
  std::mt19937_64 rng(16);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector3d n = random_unit_vector(rng);
    for (double theta : {M_PI / 2 - 1e-6, M_PI / 2, M_PI / 2 + 1e-6}) {
      EXPECT_LT((runtime_log(exp_so3(theta * n)) - theta * n).norm(), 2e-6);
    }
  }
}

TEST(LogMap, RejectsNonFinite) {
  rbd::Mat3 R = rbd::identity();
  R.m[0][1] = INFINITY;
  rbd::Vec3 phi{};
  EXPECT_EQ(rbd::so3_log(R, &phi), rbd::Status::kNotFinite);
  EXPECT_EQ(rbd::so3_log(rbd::identity(), nullptr), rbd::Status::kInvalidArgument);
}

}  // namespace
