#include "dataset.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <stdexcept>

namespace rbd::trainer {
namespace fs = std::filesystem;
using rbd::host::NpyDtype;
using rbd::host::NpyFile;

namespace {

[[noreturn]] void fail(const std::string& where, const std::string& what) {
  throw std::runtime_error(where + ": " + what);
}

NpyFile open_array(const std::string& dir, const std::string& name, NpyDtype dtype, const char* dtype_name,
                   const std::vector<std::int64_t>& shape, const char* shape_text) {
  const std::string path = dir + "/" + name;
  if (!fs::exists(path)) {
    fail(path, std::string("missing (the dataset needs ") + dtype_name + " " + shape_text +
                   "; was the dataset written completely?)");
  }
  NpyFile file(path);
  if (file.dtype() != dtype) {
    fail(path, std::string("expected dtype ") + rbd::host::npy_descr(dtype) + ", got " +
                   rbd::host::npy_descr(file.dtype()));
  }
  file.require_shape(shape);
  return file;
}

std::uint64_t splitmix64(std::uint64_t& state) {
  std::uint64_t z = (state += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

}  // namespace

DatasetMeta read_dataset_meta(const std::string& dir) {
  const std::string path = dir + "/meta.json";
  if (!fs::is_directory(dir)) {
    fail(dir, "no such dataset directory");
  }
  std::ifstream in(path);
  if (!in) {
    fail(path, "missing (not a dataset directory? ./rbd datagen writes one)");
  }
  DatasetMeta m;
  try {
    m.raw = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    fail(path, std::string("not valid JSON: ") + e.what());
  }
  const nlohmann::json& j = m.raw;
  try {
    if (j.value("format", std::string()) != "rbd-dataset") {
      fail(path, "\"format\" must be \"rbd-dataset\"");
    }
    if (!j.contains("version")) {
      fail(path, "no \"version\"");
    }
    m.body = j.value("body", std::string("unknown"));
    m.dt = j.at("dt").get<double>();
    m.steps = j.at("steps").get<std::int64_t>();
    m.n = j.at("n").get<std::int64_t>();
    const auto image = j.at("image").get<std::vector<std::int64_t>>();
    if (image.size() != 3 || image[2] != 3 || image[0] <= 0 || image[1] <= 0) {
      fail(path, "\"image\" must be [H, W, 3]");
    }
    m.height = image[0];
    m.width = image[1];
    const auto J = j.at("J").get<std::vector<std::vector<double>>>();
    if (J.size() != 3 || J[0].size() != 3 || J[1].size() != 3 || J[2].size() != 3) {
      fail(path, "\"J\" must be a 3x3 nested list");
    }
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        m.J[static_cast<std::size_t>(3 * r + c)] = J[static_cast<std::size_t>(r)][static_cast<std::size_t>(c)];
      }
    }
  } catch (const nlohmann::json::exception& e) {
    fail(path, std::string("missing or mistyped key: ") + e.what());
  }
  if (!(m.dt > 0.0) || !std::isfinite(m.dt)) fail(path, "\"dt\" must be > 0");
  if (m.steps < 1) fail(path, "\"steps\" must be >= 1");
  if (m.n < 1) fail(path, "\"n\" must be >= 1");
  return m;
}

Dataset::Dataset(const std::string& dir)
    : dir_(dir),
      meta_(read_dataset_meta(dir)),
      images_(open_array(dir, "images.npy", NpyDtype::kUint8, "uint8",
                         {meta_.n, meta_.steps + 1, meta_.height, meta_.width, 3}, "(N, T+1, H, W, 3)")),
      quat_(open_array(dir, "quat.npy", NpyDtype::kFloat64, "float64", {meta_.n, meta_.steps + 1, 4},
                       "(N, T+1, 4)")),
      pi_(open_array(dir, "pi.npy", NpyDtype::kFloat64, "float64", {meta_.n, meta_.steps + 1, 3}, "(N, T+1, 3)")),
      omega_(open_array(dir, "omega.npy", NpyDtype::kFloat64, "float64", {meta_.n, meta_.steps + 1, 3},
                        "(N, T+1, 3)")) {}

const std::uint8_t* Dataset::image(std::int64_t k, std::int64_t t) const {
  return images_.as_uint8() + (k * frames() + t) * image_bytes();
}
const double* Dataset::inertial_q_body(std::int64_t k, std::int64_t t) const {
  return quat_.as_float64() + (k * frames() + t) * 4;
}
const double* Dataset::pi_body(std::int64_t k, std::int64_t t) const { return pi_.as_float64() + (k * frames() + t) * 3; }
const double* Dataset::omega_body(std::int64_t k, std::int64_t t) const {
  return omega_.as_float64() + (k * frames() + t) * 3;
}

std::uint64_t mix_seed(std::uint64_t a, std::uint64_t b) {
  std::uint64_t s = a ^ (0x632BE59BD9B4E019ull * (b + 1));
  return splitmix64(s);
}

void portable_shuffle(std::vector<std::int64_t>& items, std::uint64_t seed) {
  std::uint64_t state = seed;
  for (std::size_t i = items.size(); i > 1; --i) {
    // Unbiased enough for i << 2^64 (modulo bias < i / 2^64).
    const std::size_t j = static_cast<std::size_t>(splitmix64(state) % i);
    std::swap(items[i - 1], items[j]);
  }
}

nlohmann::json dataset_record(const DatasetMeta& m) {
  return {{"body", m.body},
          {"n", m.n},
          {"steps", m.steps},
          {"dt", m.dt},
          {"image", {m.height, m.width, 3}},
          {"J", {{m.J[0], m.J[1], m.J[2]}, {m.J[3], m.J[4], m.J[5]}, {m.J[6], m.J[7], m.J[8]}}},
          {"seed", m.raw.value("seed", nlohmann::json())}};
}

Split make_split(std::int64_t n, std::uint64_t seed) {
  if (n < 3) {
    throw std::runtime_error("split: need at least 3 trajectories (train, validation, test), got " +
                             std::to_string(n));
  }
  std::vector<std::int64_t> order(static_cast<std::size_t>(n));
  for (std::int64_t i = 0; i < n; ++i) order[static_cast<std::size_t>(i)] = i;
  portable_shuffle(order, mix_seed(seed, 0x5B117));
  auto n_test = std::max<std::int64_t>(1, std::llround(0.2 * static_cast<double>(n)));
  auto n_val = std::max<std::int64_t>(1, std::llround(0.08 * static_cast<double>(n)));
  if (n_test + n_val >= n) {
    n_test = 1;
    n_val = 1;
  }
  Split s;
  s.seed = seed;
  s.test.assign(order.begin(), order.begin() + n_test);
  s.val.assign(order.begin() + n_test, order.begin() + n_test + n_val);
  s.train.assign(order.begin() + n_test + n_val, order.end());
  for (auto* part : {&s.train, &s.val, &s.test}) std::sort(part->begin(), part->end());
  return s;
}

nlohmann::json split_to_json(const Split& split) {
  return {{"seed", split.seed},
          {"fractions", {{"train", 0.72}, {"val", 0.08}, {"test", 0.2}}},
          {"by", "trajectory"},
          {"train", split.train},
          {"val", split.val},
          {"test", split.test}};
}

Split split_from_json(const nlohmann::json& j) {
  Split s;
  s.seed = j.at("seed").get<std::uint64_t>();
  s.train = j.at("train").get<std::vector<std::int64_t>>();
  s.val = j.at("val").get<std::vector<std::int64_t>>();
  s.test = j.at("test").get<std::vector<std::int64_t>>();
  return s;
}

const std::vector<std::int64_t>& split_part(const Split& split, const std::string& name) {
  if (name == "train") return split.train;
  if (name == "val") return split.val;
  if (name == "test") return split.test;
  throw std::runtime_error("unknown split '" + name + "' (expected train, val or test)");
}

}  // namespace rbd::trainer
