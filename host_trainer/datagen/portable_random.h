// Random variates that are the same bits on every standard library.
//
// std::mt19937_64's output sequence is fixed by the C++ standard, but the
// std:: distributions are not (libstdc++, libc++ and MSVC differ). So only
// the engine's raw 64-bit output is used, and every variate is derived from
// it here with + - * / sqrt only (no libm transcendentals, whose last bits
// differ between C libraries).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <random>

namespace rbd::datagen {

class PortableRandom {
 public:
  explicit PortableRandom(std::uint64_t seed) : engine_(seed) {}

  // Uniform on [0, 1): the top 53 bits of one engine output times 2^-53.
  double uniform01();

  // Uniform on [-1, 1).
  double uniform_symmetric() { return 2.0 * uniform01() - 1.0; }

  // Uniform on the unit sphere S^2: rejection sampling of the unit ball in
  // the cube [-1, 1)^3 (acceptance pi/6), then normalisation.
  Eigen::Vector3d unit_vector();

  // Uniform on SO(3) (Haar measure): a uniform point of S^3 by rejection
  // sampling of the 4-ball (acceptance pi^2/32), as a unit quaternion with
  // w >= 0 (q and -q are the same rotation).
  Eigen::Quaterniond rotation();

  std::uint64_t raw() { return engine_(); }

 private:
  std::mt19937_64 engine_;
};

}  // namespace rbd::datagen
