// A dataset on disk (data/<name>/, docs: ARCHITECTURE.md "Dataset on disk"),
// memory-mapped, checked for consistency once when opened; the train /
// validation / test split by trajectory; portable seeded shuffles.
//
// Host-side code: errors are std::runtime_error naming the file and the
// problem.
#pragma once

#include <nlohmann/json.hpp>

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "npy.h"

namespace rbd::trainer {

struct DatasetMeta {
  std::string body;
  std::array<double, 9> J{};  // row-major, body frame
  double dt = 0.0;
  std::int64_t steps = 0;     // T: each trajectory has T + 1 frames
  std::int64_t n = 0;         // trajectories
  std::int64_t height = 0;
  std::int64_t width = 0;
  nlohmann::json raw;         // meta.json as read
};

class Dataset {
 public:
  // Opens <dir>/meta.json, images.npy, quat.npy, pi.npy, omega.npy and checks
  // dtypes and shapes against meta.json.
  explicit Dataset(const std::string& dir);

  const std::string& dir() const { return dir_; }
  const DatasetMeta& meta() const { return meta_; }
  std::int64_t trajectories() const { return meta_.n; }
  std::int64_t frames() const { return meta_.steps + 1; }
  std::int64_t image_bytes() const { return meta_.height * meta_.width * 3; }

  // Frame t of trajectory k: H x W x 3 uint8 (HWC).
  const std::uint8_t* image(std::int64_t k, std::int64_t t) const;
  // [w, x, y, z], body -> inertial.
  const double* inertial_q_body(std::int64_t k, std::int64_t t) const;
  const double* pi_body(std::int64_t k, std::int64_t t) const;
  const double* omega_body(std::int64_t k, std::int64_t t) const;

 private:
  std::string dir_;
  DatasetMeta meta_;
  rbd::host::NpyFile images_;
  rbd::host::NpyFile quat_;
  rbd::host::NpyFile pi_;
  rbd::host::NpyFile omega_;
};

// Reads and checks <dir>/meta.json alone.
DatasetMeta read_dataset_meta(const std::string& dir);

// The dataset as a run's config.json records it ("dataset": body, n, steps,
// dt, image, the true J and the seed). The true J is there for the
// evaluation's figures only (docs/training.md).
nlohmann::json dataset_record(const DatasetMeta& m);

struct Split {
  std::uint64_t seed = 0;
  std::vector<std::int64_t> train, val, test;  // trajectory indices, ascending
};

// Split by trajectory: a seeded permutation of 0..n-1; the first
// round(0.2 n) are test, the next round(0.08 n) validation, the rest (about
// 0.72 n) training; each part gets at least one trajectory (n >= 3).
Split make_split(std::int64_t n, std::uint64_t seed);
nlohmann::json split_to_json(const Split& split);
Split split_from_json(const nlohmann::json& j);
const std::vector<std::int64_t>& split_part(const Split& split, const std::string& name);  // train|val|test

// Fisher-Yates with SplitMix64: the same permutation on every platform and
// standard library (std::shuffle's is unspecified).
void portable_shuffle(std::vector<std::int64_t>& items, std::uint64_t seed);
std::uint64_t mix_seed(std::uint64_t a, std::uint64_t b);

}  // namespace rbd::trainer
