// Quaternions, matrices, hat/vee, Shepperd's method, S^2 x S^2 Gram-Schmidt
// and the two-frame angular velocity, against Eigen in double precision.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <iostream>
#include <limits>
#include <random>

#include "rbd/dynamics.h"
#include "rbd/so3.h"
#include "test_support.h"

namespace {

using rbd_test::random_quaternion;
using rbd_test::random_unit_vector;
using rbd_test::to_eigen;
using rbd_test::to_float;

double quat_distance_up_to_sign(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  return std::min((a.coeffs() - b.coeffs()).cwiseAbs().maxCoeff(), (a.coeffs() + b.coeffs()).cwiseAbs().maxCoeff());
}

TEST(Linalg, HatVeeAndCross) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<float> u(-3.0f, 3.0f);
  for (int i = 0; i < 1000; ++i) {
    const rbd::Vec3 a{u(rng), u(rng), u(rng)};
    const rbd::Vec3 b{u(rng), u(rng), u(rng)};
    const rbd::Vec3 hb = rbd::matvec(rbd::hat(a), b);
    const Eigen::Vector3d ref = to_eigen(a).cross(to_eigen(b));
    EXPECT_LT((to_eigen(hb) - ref).norm(), 1e-5);
    const rbd::Vec3 back = rbd::vee(rbd::hat(a));
    EXPECT_EQ(back.x, a.x);
    EXPECT_EQ(back.y, a.y);
    EXPECT_EQ(back.z, a.z);
    EXPECT_LT((to_eigen(rbd::cross(a, b)) - ref).norm(), 1e-5);
  }
}

TEST(Quaternion, ProductMatchesEigenAndComposesRotations) {
  std::mt19937_64 rng(2);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Quaterniond p = random_quaternion(rng);
    const Eigen::Quaterniond q = random_quaternion(rng);
    const rbd::Quat pq = rbd::quat_mul(to_float(p), to_float(q));
    EXPECT_LT(quat_distance_up_to_sign(to_eigen(pq), p * q), 1e-6);
    // R(p (x) q) = R(p) R(q): the product composes body -> inertial maps.
    const Eigen::Matrix3d composed = to_eigen(rbd::quat_to_matrix(to_float(p))) * to_eigen(rbd::quat_to_matrix(to_float(q)));
    EXPECT_LT((to_eigen(rbd::quat_to_matrix(pq)) - composed).cwiseAbs().maxCoeff(), 1e-6);
    // q (x) q* = identity.
    const rbd::Quat one = rbd::quat_mul(to_float(q), rbd::quat_conj(to_float(q)));
    EXPECT_NEAR(one.w, 1.0f, 1e-6f);
    EXPECT_NEAR(one.x, 0.0f, 1e-6f);
  }
}

TEST(Quaternion, MatrixAndShepperdRoundTripTenThousandRotations) {
  std::mt19937_64 rng(3);
  double max_matrix_err = 0.0;
  double max_shepperd_err = 0.0;
  double max_roundtrip_err = 0.0;
  for (int i = 0; i < 10000; ++i) {
    const Eigen::Quaterniond q_ref = random_quaternion(rng);
    const rbd::Quat q = to_float(q_ref);
    // q -> R against Eigen.
    const rbd::Mat3 R = rbd::quat_to_matrix(q);
    max_matrix_err = std::max(max_matrix_err, (to_eigen(R) - q_ref.toRotationMatrix()).cwiseAbs().maxCoeff());
    // R -> q (Shepperd) from Eigen's matrix rounded to float.
    rbd::Quat q_back{};
    ASSERT_EQ(rbd::shepperd_quaternion(to_float(q_ref.toRotationMatrix()), &q_back), rbd::Status::kOk);
    EXPECT_GE(q_back.w, 0.0f);
    max_shepperd_err = std::max(max_shepperd_err, quat_distance_up_to_sign(to_eigen(q_back), q_ref));
    // q -> R -> q entirely in the runtime.
    rbd::Quat q_rt{};
    ASSERT_EQ(rbd::shepperd_quaternion(R, &q_rt), rbd::Status::kOk);
    max_roundtrip_err = std::max(max_roundtrip_err, quat_distance_up_to_sign(to_eigen(q_rt), to_eigen(q)));
  }
  std::cout << "q->R max err " << max_matrix_err << ", Shepperd max err " << max_shepperd_err
            << ", runtime round trip max err " << max_roundtrip_err << "\n";
  EXPECT_LT(max_matrix_err, 1e-6);
  EXPECT_LT(max_shepperd_err, 1e-6);
  EXPECT_LT(max_roundtrip_err, 1e-6);
}

TEST(Quaternion, ShepperdEachBranch) {
  // Rotations by pi about x, y, z select the x, y, z branches (w = 0).
  for (int axis = 0; axis < 3; ++axis) {
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    n[axis] = 1.0;
    rbd::Quat q{};
    ASSERT_EQ(rbd::shepperd_quaternion(to_float(Eigen::AngleAxisd(M_PI, n).toRotationMatrix()), &q),
              rbd::Status::kOk);
    const float comps[3] = {q.x, q.y, q.z};
    EXPECT_NEAR(std::fabs(comps[axis]), 1.0f, 1e-6f) << axis;
    EXPECT_NEAR(q.w, 0.0f, 1e-6f);
  }
  rbd::Quat q{};
  ASSERT_EQ(rbd::shepperd_quaternion(rbd::identity(), &q), rbd::Status::kOk);
  EXPECT_EQ(q.w, 1.0f);
  EXPECT_EQ(q.x, 0.0f);
  rbd::Mat3 bad = rbd::identity();
  bad.m[1][2] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(rbd::shepperd_quaternion(bad, &q), rbd::Status::kNotFinite);
  EXPECT_EQ(rbd::shepperd_quaternion(rbd::identity(), nullptr), rbd::Status::kInvalidArgument);
}

TEST(Quaternion, NormalizeRejectsZeroAndNonFinite) {
  rbd::Quat out{};
  EXPECT_EQ(rbd::quat_normalize({0.0f, 0.0f, 0.0f, 0.0f}, &out), rbd::Status::kZeroNorm);
  EXPECT_EQ(rbd::quat_normalize({1e-13f, 0.0f, 0.0f, 0.0f}, &out), rbd::Status::kZeroNorm);
  EXPECT_EQ(rbd::quat_normalize({std::numeric_limits<float>::infinity(), 0.0f, 0.0f, 0.0f}, &out),
            rbd::Status::kNotFinite);
  ASSERT_EQ(rbd::quat_normalize({0.0f, 3.0f, 0.0f, 4.0f}, &out), rbd::Status::kOk);
  EXPECT_FLOAT_EQ(out.x, 0.6f);
  EXPECT_FLOAT_EQ(out.z, 0.8f);
}

// Reference S^2 x S^2 map in double: Gram-Schmidt, columns e1, e2, e3.
Eigen::Matrix3d reference_s2s2(const Eigen::Vector3d& u, const Eigen::Vector3d& v) {
  const Eigen::Vector3d e1 = u.normalized();
  const Eigen::Vector3d e2 = (v - e1.dot(v) * e1).normalized();
  Eigen::Matrix3d R;
  R.col(0) = e1;
  R.col(1) = e2;
  R.col(2) = e1.cross(e2);
  return R;
}

TEST(S2S2, GramSchmidtMatchesReferenceAndIsARotation) {
  std::mt19937_64 rng(4);
  std::normal_distribution<float> n(0.0f, 2.0f);
  double max_err = 0.0;
  double max_orth = 0.0;
  for (int i = 0; i < 10000; ++i) {
    float z[6];
    for (float& zi : z) {
      zi = n(rng);
    }
    rbd::Mat3 R{};
    const rbd::Status st = rbd::s2s2_to_rotation(z, &R);
    const Eigen::Vector3d u(z[0], z[1], z[2]);
    const Eigen::Vector3d v(z[3], z[4], z[5]);
    if (std::sin(std::acos(std::min(1.0, std::fabs(u.normalized().dot(v.normalized()))))) < 1e-5) {
      EXPECT_EQ(st, rbd::Status::kParallelVectors);
      continue;
    }
    ASSERT_EQ(st, rbd::Status::kOk);
    const Eigen::Matrix3d Rd = to_eigen(R);
    // The reference is ill-conditioned for nearly parallel u, v: scale the
    // tolerance by 1/sin(angle).
    const double sin_uv = u.normalized().cross(v.normalized()).norm();
    max_err = std::max(max_err, (Rd - reference_s2s2(u, v)).cwiseAbs().maxCoeff() * sin_uv);
    max_orth = std::max(max_orth, (Rd.transpose() * Rd - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff());
    EXPECT_NEAR(Rd.determinant(), 1.0, 1e-6);
    // The first column is u's direction; v lies in the half-plane of e1, e2.
    EXPECT_GT(Rd.col(0).dot(u), 0.0);
    EXPECT_GT(Rd.col(1).dot(v), 0.0);
  }
  std::cout << "S2xS2: max err vs reference (x sin) " << max_err << ", max |R^T R - I| " << max_orth << "\n";
  EXPECT_LT(max_err, 1e-6);
  EXPECT_LT(max_orth, 1e-6);
}

TEST(S2S2, DegenerateInputsAreStatusesNotNaNs) {
  rbd::Mat3 R = rbd::identity();
  const float zero_u[6] = {0.0f, 0.0f, 0.0f, 1.0f, 2.0f, 3.0f};
  EXPECT_EQ(rbd::s2s2_to_rotation(zero_u, &R), rbd::Status::kZeroNorm);
  const float zero_v[6] = {1.0f, 2.0f, 3.0f, 0.0f, 0.0f, 0.0f};
  EXPECT_EQ(rbd::s2s2_to_rotation(zero_v, &R), rbd::Status::kZeroNorm);
  const float parallel[6] = {1.0f, 2.0f, 3.0f, 3.0f, 6.0f, 9.0f};
  EXPECT_EQ(rbd::s2s2_to_rotation(parallel, &R), rbd::Status::kParallelVectors);
  const float antiparallel[6] = {1.0f, 2.0f, 3.0f, -2.0f, -4.0f, -6.0f};
  EXPECT_EQ(rbd::s2s2_to_rotation(antiparallel, &R), rbd::Status::kParallelVectors);
  const float with_nan[6] = {1.0f, std::numeric_limits<float>::quiet_NaN(), 0.0f, 0.0f, 1.0f, 0.0f};
  EXPECT_EQ(rbd::s2s2_to_rotation(with_nan, &R), rbd::Status::kNotFinite);
  EXPECT_EQ(rbd::s2s2_to_rotation(nullptr, &R), rbd::Status::kInvalidArgument);
  // The failed calls left R untouched.
  EXPECT_EQ(R.m[0][0], 1.0f);
  EXPECT_EQ(R.m[0][1], 0.0f);
  // Nearly parallel (1e-4 rad) but above the threshold: still a rotation,
  // thanks to the second Gram-Schmidt projection.
  const float nearly[6] = {1.0f, 0.0f, 0.0f, 1.0f, 1e-4f, 0.0f};
  ASSERT_EQ(rbd::s2s2_to_rotation(nearly, &R), rbd::Status::kOk);
  const Eigen::Matrix3d Rd = to_eigen(R);
  EXPECT_LT((Rd.transpose() * Rd - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_NEAR(R.m[1][1], 1.0f, 1e-6f);  // e2 = y axis
}

TEST(AngularVelocity, RecoversBodyOmegaFromTwoFrames) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> speed(0.0, 2500.0);  // |Omega| dt up to 2.5 rad
  const double dt = 1e-3;
  double max_rel = 0.0;
  for (int i = 0; i < 10000; ++i) {
    const Eigen::Matrix3d R_t = random_quaternion(rng).toRotationMatrix();
    const Eigen::Vector3d omega = random_unit_vector(rng) * speed(rng);
    // Constant body angular velocity: R_{t+1} = R_t exp(dt hat(Omega)).
    const Eigen::Matrix3d R_t1 = R_t * Eigen::AngleAxisd(omega.norm() * dt, omega.normalized()).toRotationMatrix();
    rbd::Vec3 omega_body{};
    ASSERT_EQ(rbd::body_angular_velocity(to_float(R_t), to_float(R_t1), static_cast<float>(dt), &omega_body),
              rbd::Status::kOk);
    // Float matrices carry ~6e-8 absolute error per entry; relative to
    // |Omega| dt that limits the accuracy of slow spins.
    const double err = (to_eigen(omega_body) - omega).norm() * dt;
    max_rel = std::max(max_rel, err);
  }
  std::cout << "omega from two frames: max |error| * dt = " << max_rel << " rad\n";
  EXPECT_LT(max_rel, 1e-6);
}

TEST(AngularVelocity, RejectsBadTimeStep) {
  rbd::Vec3 w{};
  EXPECT_EQ(rbd::body_angular_velocity(rbd::identity(), rbd::identity(), 0.0f, &w), rbd::Status::kNonPositiveTimeStep);
  EXPECT_EQ(rbd::body_angular_velocity(rbd::identity(), rbd::identity(), -1e-3f, &w),
            rbd::Status::kNonPositiveTimeStep);
  EXPECT_EQ(rbd::body_angular_velocity(rbd::identity(), rbd::identity(), std::numeric_limits<float>::quiet_NaN(), &w),
            rbd::Status::kNonPositiveTimeStep);
  ASSERT_EQ(rbd::body_angular_velocity(rbd::identity(), rbd::identity(), 1e-3f, &w), rbd::Status::kOk);
  EXPECT_EQ(w.x, 0.0f);  // identical frames: Omega = 0 exactly
  EXPECT_EQ(w.y, 0.0f);
  EXPECT_EQ(w.z, 0.0f);
}

TEST(Inertia, AcceptsBodiesRejectsNonBodies) {
  rbd::Inertia inertia{};
  // The paper's non-uniform prism J3: positive definite.
  const rbd::Mat3 J3{{{0.47f, 0.0f, -0.28f}, {0.0f, 1.61f, -0.49f}, {-0.28f, -0.49f, 1.83f}}};
  ASSERT_EQ(rbd::make_inertia(J3, &inertia), rbd::Status::kOk);
  const Eigen::Matrix3d product = to_eigen(inertia.J) * to_eigen(inertia.J_inv);
  EXPECT_LT((product - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-6);
  EXPECT_LT((to_eigen(inertia.J_inv) - to_eigen(J3).inverse()).cwiseAbs().maxCoeff(), 1e-5);
  // The paper's printed non-uniform cube J2 has a negative determinant.
  const rbd::Mat3 J2{{{0.17f, 0.0f, -0.56f}, {0.0f, 0.17f, -0.99f}, {-0.56f, -0.99f, 0.17f}}};
  EXPECT_LT(to_eigen(J2).determinant(), 0.0);
  EXPECT_EQ(rbd::make_inertia(J2, &inertia), rbd::Status::kNotPositiveDefinite);
  // Not symmetric, singular, negative, NaN.
  const rbd::Mat3 asym{{{1.0f, 0.1f, 0.0f}, {0.0f, 1.0f, 0.0f}, {0.0f, 0.0f, 1.0f}}};
  EXPECT_EQ(rbd::make_inertia(asym, &inertia), rbd::Status::kNotPositiveDefinite);
  const rbd::Mat3 singular{{{1.0f, 1.0f, 0.0f}, {1.0f, 1.0f, 0.0f}, {0.0f, 0.0f, 1.0f}}};
  EXPECT_EQ(rbd::make_inertia(singular, &inertia), rbd::Status::kNotPositiveDefinite);
  const rbd::Mat3 negative{{{-1.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, {0.0f, 0.0f, 1.0f}}};
  EXPECT_EQ(rbd::make_inertia(negative, &inertia), rbd::Status::kNotPositiveDefinite);
  rbd::Mat3 with_nan = rbd::identity();
  with_nan.m[2][2] = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(rbd::make_inertia(with_nan, &inertia), rbd::Status::kNotFinite);
}

TEST(Status, EveryCodeHasAName) {
  for (int s = 0; s <= static_cast<int>(rbd::Status::kRateOutOfRange); ++s) {
    const char* name = rbd::status_name(static_cast<rbd::Status>(s));
    ASSERT_NE(name, nullptr);
    EXPECT_STRNE(name, "unknown_status") << s;
  }
  EXPECT_STREQ(rbd::status_name(static_cast<rbd::Status>(200)), "unknown_status");
}

}  // namespace
