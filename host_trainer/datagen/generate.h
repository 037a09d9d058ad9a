// Generating a dataset (initial conditions, ground truth, images) and
// writing it in the documented layout (docs/datasets.md):
//   meta.json, images.npy (uint8 N x (T+1) x H x W x 3), quat.npy,
//   pi.npy, omega.npy (float64 N x (T+1) x {4,3,3}), preview.png.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "bodies.h"
#include "render.h"

namespace rbd::datagen {

inline constexpr const char* kGeneratorVersion = "1.0.0";
inline constexpr int kDatasetFormatVersion = 1;

struct DatasetConfig {
  std::string body;
  int n = 1000;              // trajectories
  int steps = 100;           // T: frames 0..T are stored
  double dt = 1e-3;          // seconds between frames
  std::uint64_t seed = 0;
  int image_size = 28;
  int supersample = 4;
  int substeps = 100;        // ground-truth RK4 steps per frame
  double pi_norm = 50.0;     // |Pi_0|
  int threads = 1;
};

struct Dataset {
  DatasetConfig config;
  Body body;
  CameraConfig camera;
  std::vector<std::uint8_t> images;  // N (T+1) H W 3
  std::vector<double> quat;          // N (T+1) 4
  std::vector<double> pi;            // N (T+1) 3
  std::vector<double> omega;         // N (T+1) 3
};

// Validates the configuration; throws std::invalid_argument with the reason.
void validate(const DatasetConfig& config);

// Draws the initial conditions in trajectory order from one PortableRandom
// (so the result does not depend on `threads`), then simulates and renders
// the trajectories on `threads` threads. `on_progress(done)` is called from
// the calling thread with the number of finished trajectories.
Dataset generate(const DatasetConfig& config, const std::function<void(int)>& on_progress = {});

// meta.json text (pretty-printed, keys sorted).
std::string meta_json(const Dataset& dataset);

// Writes every file into a staging directory and renames it to `out_dir`
// (replacing an existing one only if `force`): a killed run never leaves a
// complete-looking dataset behind.
void write_dataset(const Dataset& dataset, const std::string& out_dir, bool force);

// A grid of `rows` trajectories x frames every `frame_stride` steps, each
// frame scaled up `zoom` times (nearest), RGB bytes; width/height returned.
std::vector<std::uint8_t> preview_grid(const Dataset& dataset, int rows, int frame_stride, int zoom, int* width,
                                       int* height);

}  // namespace rbd::datagen
