// Internal to the trainer library (LibTorch): the run configuration as
// stored in config.json, checkpoints, and batches of frames from a dataset.
#pragma once

#include <nlohmann/json.hpp>
#include <torch/types.h>

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "dataset.h"
#include "hgn.h"
#include "models.h"

namespace rbd::trainer {

struct RunConfig {
  nlohmann::json json;  // config.json
  ModelKind model = ModelKind::kSo3;
  double dt = 0.0;
  std::int64_t substeps = 1;
  std::int64_t encoder_width = 1;  // absent in runs written before the option: 1
  std::int64_t seq_len = 10;
  std::string data_dir;
};

RunConfig read_run_config(const std::string& run_dir);

torch::Device parse_device(const std::string& name);  // cpu | cuda (checked available)

// The model of a run with the weights of `checkpoint_path`, on `device`:
// so3, lstm or node (load_model; an hgn run is refused with a message), or
// hgn (load_hgn_model; other runs are refused).
std::shared_ptr<SequenceModel> load_model(const RunConfig& config, const std::string& checkpoint_path,
                                          const torch::Device& device);
std::shared_ptr<HgnModel> load_hgn_model(const RunConfig& config, const std::string& checkpoint_path,
                                         const torch::Device& device);

// Frames t0 .. t0+count-1 of each (trajectory, t0), as float (B, count, 3, H, W)
// in [0,1] on `device`.
torch::Tensor load_frames(const Dataset& data, const std::vector<std::pair<std::int64_t, std::int64_t>>& starts,
                          std::int64_t count, const torch::Device& device);

}  // namespace rbd::trainer
