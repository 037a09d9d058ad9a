// A tiny dataset for the trainer's tests, written in the on-disk dataset
// format without the dataset generator: trajectories integrated by the
// flight runtime's rollout, images a smooth deterministic function of the
// rotation (three Gaussian blobs, red/green/blue, at the image-plane
// projections of the body axes e1, e2, e3, brighter towards the camera).
// The first two rows of R are readable from the blob positions, so the image
// determines the rotation.
#pragma once

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "npy.h"
#include "rbd/dynamics.h"
#include "rbd/so3.h"

namespace rbd_test {

struct TinyDataset {
  int n = 8;
  int steps = 15;
  double dt = 0.02;
  double pi_norm = 10.0;
  double J[3] = {1.0, 2.0, 3.0};  // principal moments (J diagonal)
  std::uint64_t seed = 1;
};

inline void render_axes(const rbd::Mat3& R, std::uint8_t* image) {
  constexpr int kSize = 28;
  constexpr double kCenter = 13.5, kArm = 9.0, kSigma = 3.0;
  for (int y = 0; y < kSize; ++y) {
    for (int x = 0; x < kSize; ++x) {
      for (int c = 0; c < 3; ++c) {
        const double px = kCenter + kArm * R.m[0][c];
        const double py = kCenter - kArm * R.m[1][c];
        const double brightness = 0.6 + 0.4 * R.m[2][c];
        const double d2 = (x - px) * (x - px) + (y - py) * (y - py);
        const double v = 255.0 * brightness * std::exp(-d2 / (2.0 * kSigma * kSigma));
        image[(y * kSize + x) * 3 + c] = static_cast<std::uint8_t>(std::lround(std::min(255.0, v)));
      }
    }
  }
}

inline void write_tiny_dataset(const std::string& dir, const TinyDataset& spec = TinyDataset()) {
  namespace fs = std::filesystem;
  fs::create_directories(dir);
  const int frames = spec.steps + 1;
  rbd::Inertia inertia{};
  const rbd::Mat3 J{{{static_cast<float>(spec.J[0]), 0, 0}, {0, static_cast<float>(spec.J[1]), 0},
                     {0, 0, static_cast<float>(spec.J[2])}}};
  if (!rbd::ok(rbd::make_inertia(J, &inertia))) throw std::runtime_error("tiny dataset: bad J");
  std::mt19937_64 rng(spec.seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<std::uint8_t> images(static_cast<std::size_t>(spec.n) * frames * 28 * 28 * 3);
  std::vector<double> quat(static_cast<std::size_t>(spec.n) * frames * 4), pi(static_cast<std::size_t>(spec.n) * frames * 3),
      omega(pi.size());
  std::vector<rbd::RigidBodyState> states(static_cast<std::size_t>(spec.steps));
  for (int k = 0; k < spec.n; ++k) {
    double q[4], p[3];
    double qn = 0, pn = 0;
    for (double& v : q) { v = normal(rng); qn += v * v; }
    for (double& v : p) { v = normal(rng); pn += v * v; }
    rbd::RigidBodyState s0{};
    s0.inertial_q_body = {static_cast<float>(q[0] / std::sqrt(qn)), static_cast<float>(q[1] / std::sqrt(qn)),
                          static_cast<float>(q[2] / std::sqrt(qn)), static_cast<float>(q[3] / std::sqrt(qn))};
    const double scale = spec.pi_norm / std::sqrt(pn);
    s0.pi_body = {static_cast<float>(p[0] * scale), static_cast<float>(p[1] * scale), static_cast<float>(p[2] * scale)};
    const rbd::IntegratorConfig config{static_cast<float>(spec.dt), 4};
    if (!rbd::ok(rbd::rollout(s0, inertia, config, static_cast<std::uint32_t>(spec.steps), states.data(),
                              static_cast<std::uint32_t>(states.size())))) {
      throw std::runtime_error("tiny dataset: rollout failed");
    }
    for (int t = 0; t < frames; ++t) {
      const rbd::RigidBodyState& s = t == 0 ? s0 : states[static_cast<std::size_t>(t - 1)];
      const std::size_t i = static_cast<std::size_t>(k) * frames + static_cast<std::size_t>(t);
      const rbd::Quat& qq = s.inertial_q_body;
      quat[4 * i + 0] = qq.w; quat[4 * i + 1] = qq.x; quat[4 * i + 2] = qq.y; quat[4 * i + 3] = qq.z;
      const rbd::Vec3 w = rbd::body_angular_velocity_from_momentum(s.pi_body, inertia.J_inv);
      pi[3 * i + 0] = s.pi_body.x; pi[3 * i + 1] = s.pi_body.y; pi[3 * i + 2] = s.pi_body.z;
      omega[3 * i + 0] = w.x; omega[3 * i + 1] = w.y; omega[3 * i + 2] = w.z;
      render_axes(rbd::quat_to_matrix(qq), images.data() + i * 28 * 28 * 3);
    }
  }
  using rbd::host::NpyDtype;
  const std::int64_t N = spec.n, F = frames;
  rbd::host::write_npy(dir + "/images.npy", NpyDtype::kUint8, {N, F, 28, 28, 3}, images.data(), images.size());
  rbd::host::write_npy(dir + "/quat.npy", NpyDtype::kFloat64, {N, F, 4}, quat.data(), quat.size() * 8);
  rbd::host::write_npy(dir + "/pi.npy", NpyDtype::kFloat64, {N, F, 3}, pi.data(), pi.size() * 8);
  rbd::host::write_npy(dir + "/omega.npy", NpyDtype::kFloat64, {N, F, 3}, omega.data(), omega.size() * 8);
  const nlohmann::json meta = {
      {"format", "rbd-dataset"},
      {"version", 1},
      {"body", "test-axes"},
      {"J", {{spec.J[0], 0.0, 0.0}, {0.0, spec.J[1], 0.0}, {0.0, 0.0, spec.J[2]}}},
      {"dt", spec.dt},
      {"steps", spec.steps},
      {"n", spec.n},
      {"image", {28, 28, 3}},
      {"seed", spec.seed},
      {"renderer", "test: Gaussian blobs at the projected body axes"},
      {"quaternion", "Hamilton [w,x,y,z], body -> inertial"}};
  std::ofstream(dir + "/meta.json") << meta.dump(2) << "\n";
}

}  // namespace rbd_test
