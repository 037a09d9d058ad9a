// Helpers shared by the unit tests: conversions between the runtime's float
// types and Eigen's double types (the independent reference), random
// rotations, and float ulp distances.
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>

#include "golden/golden_runtime.h"
#include "rbd/linalg.h"

namespace rbd_test {

inline Eigen::Matrix3d to_eigen(const rbd::Mat3& a) {
  Eigen::Matrix3d m;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      m(r, c) = static_cast<double>(a.m[r][c]);
    }
  }
  return m;
}

inline rbd::Mat3 to_float(const Eigen::Matrix3d& m) {
  rbd::Mat3 a{};
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      a.m[r][c] = static_cast<float>(m(r, c));
    }
  }
  return a;
}

inline Eigen::Vector3d to_eigen(const rbd::Vec3& v) {
  return {static_cast<double>(v.x), static_cast<double>(v.y), static_cast<double>(v.z)};
}

inline rbd::Vec3 to_float(const Eigen::Vector3d& v) {
  return {static_cast<float>(v.x()), static_cast<float>(v.y()), static_cast<float>(v.z())};
}

inline Eigen::Quaterniond to_eigen(const rbd::Quat& q) {
  return Eigen::Quaterniond(static_cast<double>(q.w), static_cast<double>(q.x), static_cast<double>(q.y),
                            static_cast<double>(q.z));
}

inline rbd::Quat to_float(const Eigen::Quaterniond& q) {
  return {static_cast<float>(q.w()), static_cast<float>(q.x()), static_cast<float>(q.y()),
          static_cast<float>(q.z())};
}

// Uniform on SO(3): a normalised 4-d Gaussian is uniform on S^3.
inline Eigen::Quaterniond random_quaternion(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Quaterniond q(n(rng), n(rng), n(rng), n(rng));
  q.normalize();
  return q;
}

inline Eigen::Vector3d random_unit_vector(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector3d v(n(rng), n(rng), n(rng));
  return v.normalized();
}

// Angle between two rotations, in radians.
inline double rotation_angle_between(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

// Distance in units in the last place between two finite floats (0 if equal,
// also for +0 and -0).
inline std::int64_t ulp_distance(float a, float b) {
  auto ordered = [](float f) {
    std::int32_t i = 0;
    std::memcpy(&i, &f, sizeof i);
    return i < 0 ? static_cast<std::int64_t>(INT32_MIN) - i : static_cast<std::int64_t>(i);
  };
  const std::int64_t d = ordered(a) - ordered(b);
  return d < 0 ? -d : d;
}

// FNV-1a 64 over the bit patterns of floats (one definition, shared with
// the golden checks of every target).
using BitHash = rbd_golden::BitHash;

}  // namespace rbd_test
