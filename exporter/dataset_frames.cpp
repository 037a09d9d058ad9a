#include "dataset_frames.h"

#include <Eigen/Geometry>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "rbd/so3.h"

namespace rbd::exporter {

std::string dataset_fnv1a(const std::string& dir) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (const char* f : {"meta.json", "images.npy", "quat.npy", "pi.npy", "omega.npy"}) {
    std::ifstream in(dir + "/" + f, std::ios::binary);
    std::vector<char> buf(1 << 20);
    while (in) {
      in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
      for (std::streamsize i = 0; i < in.gcount(); ++i) {
        h ^= static_cast<unsigned char>(buf[static_cast<std::size_t>(i)]);
        h *= 0x100000001b3ull;
      }
    }
  }
  char out[32];
  std::snprintf(out, sizeof out, "fnv1a64:%016llx", static_cast<unsigned long long>(h));
  return out;
}


std::vector<std::vector<std::uint8_t>> calibration_frames(const rbd::trainer::Dataset& data,
                                                          const rbd::trainer::Split& split, int n) {
  std::vector<std::vector<std::uint8_t>> frames;
  const std::size_t bytes = static_cast<std::size_t>(data.image_bytes());
  for (int i = 0; i < n; ++i) {
    const std::int64_t k = split.train[static_cast<std::size_t>(i) % split.train.size()];
    const std::int64_t t = (static_cast<std::int64_t>(i) * 7) % data.frames();
    frames.emplace_back(data.image(k, t), data.image(k, t) + bytes);
  }
  return frames;
}

std::vector<double> latent_difference_deg(RuntimeModel& a, RuntimeModel& b, const rbd::trainer::Dataset& data,
                                          const std::vector<std::int64_t>& trajectories, std::int64_t step) {
  const std::size_t bytes = static_cast<std::size_t>(data.image_bytes());
  std::vector<double> angles;
  for (std::int64_t k : trajectories) {
    for (std::int64_t t = 0; t < data.frames(); t += step) {
      rbd::Mat3 Ra{}, Rb{};
      if (a.predictor.encode(data.image(k, t), bytes, &Ra) != rbd::Status::kOk ||
          b.predictor.encode(data.image(k, t), bytes, &Rb) != rbd::Status::kOk) {
        continue;
      }
      Eigen::Matrix3d ea, eb;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
          ea(r, c) = static_cast<double>(Ra.m[r][c]);
          eb(r, c) = static_cast<double>(Rb.m[r][c]);
        }
      angles.push_back(Eigen::AngleAxisd(ea.transpose() * eb).angle() * 180.0 / M_PI);
    }
  }
  return angles;
}

std::optional<double> runtime_rollout_mse(RuntimeModel& rt, const rbd::trainer::Dataset& data, std::int64_t k,
                                          std::int64_t horizon) {
  const std::size_t bytes = static_cast<std::size_t>(data.image_bytes());
  rbd::EstimatedState s{};
  if (rt.predictor.estimate_state(data.image(k, 0), data.image(k, 1), bytes, &s) != rbd::Status::kOk) {
    return std::nullopt;
  }
  std::vector<rbd::RigidBodyState> future(static_cast<std::size_t>(horizon + 1));
  if (rt.predictor.rollout(s.state(), static_cast<std::uint32_t>(horizon + 1), future.data(),
                           static_cast<std::uint32_t>(horizon + 1)) != rbd::Status::kOk) {
    return std::nullopt;
  }
  std::vector<std::uint8_t> img(bytes);
  double sum = 0.0;
  for (std::int64_t t = 2; t <= horizon + 1; ++t) {
    (void)rt.predictor.decode(rbd::quat_to_matrix(future[static_cast<std::size_t>(t - 1)].inertial_q_body), img.data(),
                              bytes);
    const std::uint8_t* truth = data.image(k, t);
    double e = 0.0;
    for (std::size_t i = 0; i < bytes; ++i) {
      const double d = (static_cast<double>(img[i]) - static_cast<double>(truth[i])) / 255.0;
      e += d * d;
    }
    sum += e / static_cast<double>(bytes);
  }
  return sum / static_cast<double>(horizon);
}


std::pair<double, double> mean_std(const std::vector<double>& v) {
  double m = 0.0, s = 0.0;
  if (v.empty()) return {m, s};
  for (double x : v) m += x / static_cast<double>(v.size());
  for (double x : v) s += (x - m) * (x - m) / static_cast<double>(v.size());
  return {m, std::sqrt(s)};
}

}  // namespace rbd::exporter
