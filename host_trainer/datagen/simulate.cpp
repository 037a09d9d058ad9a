#include "simulate.h"

#include <stdexcept>

namespace rbd::datagen {
namespace {

struct Rate {
  Eigen::Vector4d q_dot;  // (w, x, y, z)
  Eigen::Vector3d pi_dot;
};

// q (x) (0, w) for q = (w, x, y, z) stored as a Vector4d.
Eigen::Vector4d quat_times_pure(const Eigen::Vector4d& q, const Eigen::Vector3d& v) {
  return {-q[1] * v.x() - q[2] * v.y() - q[3] * v.z(), q[0] * v.x() + q[2] * v.z() - q[3] * v.y(),
          q[0] * v.y() - q[1] * v.z() + q[3] * v.x(), q[0] * v.z() + q[1] * v.y() - q[2] * v.x()};
}

Rate rate(const Eigen::Vector4d& q, const Eigen::Vector3d& pi, const Eigen::Matrix3d& J_inv) {
  const Eigen::Vector3d omega = J_inv * pi;
  return {0.5 * quat_times_pure(q, omega), pi.cross(omega)};
}

}  // namespace

double kinetic_energy(const Eigen::Vector3d& pi_body, const Eigen::Matrix3d& J_inv) {
  return 0.5 * pi_body.dot(J_inv * pi_body);
}

std::vector<TrueState> simulate(const Eigen::Quaterniond& q0, const Eigen::Vector3d& pi0, const Eigen::Matrix3d& J,
                                double dt, int steps, int substeps) {
  if (!(dt > 0.0) || steps < 1 || substeps < 1) {
    throw std::invalid_argument("simulate: need dt > 0, steps >= 1, substeps >= 1");
  }
  const Eigen::Matrix3d J_inv = J.inverse();
  const double h = dt / substeps;
  Eigen::Vector4d q(q0.w(), q0.x(), q0.y(), q0.z());
  q.normalize();
  Eigen::Vector3d pi = pi0;
  std::vector<TrueState> out;
  out.reserve(static_cast<std::size_t>(steps) + 1);
  auto record = [&]() {
    out.push_back({Eigen::Quaterniond(q[0], q[1], q[2], q[3]), pi, J_inv * pi});
  };
  record();
  for (int frame = 0; frame < steps; ++frame) {
    for (int s = 0; s < substeps; ++s) {
      const Rate k1 = rate(q, pi, J_inv);
      const Rate k2 = rate(q + 0.5 * h * k1.q_dot, pi + 0.5 * h * k1.pi_dot, J_inv);
      const Rate k3 = rate(q + 0.5 * h * k2.q_dot, pi + 0.5 * h * k2.pi_dot, J_inv);
      const Rate k4 = rate(q + h * k3.q_dot, pi + h * k3.pi_dot, J_inv);
      q += (h / 6.0) * (k1.q_dot + 2.0 * k2.q_dot + 2.0 * k3.q_dot + k4.q_dot);
      pi += (h / 6.0) * (k1.pi_dot + 2.0 * k2.pi_dot + 2.0 * k3.pi_dot + k4.pi_dot);
      q.normalize();
    }
    record();
  }
  return out;
}

}  // namespace rbd::datagen
