// The dataset side of rbd-export's and rbd-requantize's work: calibration
// frames, the dataset's hash, and the quantisation report's comparison of
// the int8 file with the float32 file in the flight runtime.
#pragma once

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "dataset.h"
#include "range_search.h"

namespace rbd::exporter {

// "fnv1a64:<16 hex digits>" of a dataset folder's files (the provenance's
// dataset_hash).
std::string dataset_fnv1a(const std::string& dir);

// Warns on stderr ("TOOL: warning: ...") where the dataset folder is not the
// one whose hash the model file's provenance records (an empty record: no
// warning); returns the folder's hash.
std::string warn_unless_recorded_dataset(const char* tool, const std::string& data_dir, const ModelSpec& spec);

// The split of split.json at `split_file`, or the trainer's default split of
// the dataset (seed 0) where it is empty.
trainer::Split split_or_default(const trainer::Dataset& data, const std::string& split_file);

// n calibration frames (H x W x C uint8 each), spread evenly over the
// training trajectories and their times: frame i is trajectory
// train[i mod |train|] at time 7 i mod frames.
std::vector<std::vector<std::uint8_t>> calibration_frames(const rbd::trainer::Dataset& data,
                                                          const rbd::trainer::Split& split, int n);

// The angle (degrees) between the attitudes two model files encode, on
// every `step`-th frame of the given trajectories where both encode.
std::vector<double> latent_difference_deg(RuntimeModel& a, RuntimeModel& b, const rbd::trainer::Dataset& data,
                                          const std::vector<std::int64_t>& trajectories, std::int64_t step = 5);

// Mean pixel MSE of frames 2 .. horizon + 1 predicted by the runtime from
// frames 0 and 1 of trajectory k; none if the runtime refuses the pair (a
// degenerate encoding, or a rate beyond the integrator's step:
// kRateOutOfRange) or the rollout.
std::optional<double> runtime_rollout_mse(RuntimeModel& rt, const rbd::trainer::Dataset& data, std::int64_t k,
                                          std::int64_t horizon);

// Mean and population standard deviation (0, 0 for none); the median (the
// upper one of an even count; 0 for none).
std::pair<double, double> mean_std(const std::vector<double>& v);
double median(std::vector<double> v);

// The int8 file against the float32 file on test trajectories: the latent
// attitude on every fifth frame, and the two-frame 30-step pixel MSE ×1e3 of
// both, on the trajectories both predict.
struct Int8Comparison {
  std::vector<double> latent_deg;
  std::vector<double> mse_f32, mse_int8;
  int refused_f32 = 0, refused_int8 = 0;
  std::int64_t horizon = 30;
};
Int8Comparison compare_int8_with_f32(RuntimeModel& f32, RuntimeModel& int8, const rbd::trainer::Dataset& data,
                                     const std::vector<std::int64_t>& trajectories, std::int64_t horizon);

// The report's "files", "arena_bytes", "int8_vs_f32_latent_attitude_deg"
// and "pixel_mse_x1e3" entries, added to `report`.
void add_int8_report(nlohmann::json* report, const std::string& f32_path, const std::string& int8_path,
                     const RuntimeModel& f32, const RuntimeModel& int8, const Int8Comparison& c);
// The two summary lines both tools print.
void print_int8_comparison(const Int8Comparison& c);

// After calibrate(): the range search ("output" or "none", range_search.h)
// and the bias correction (bias_correction.h), then the int8 file. Both
// tools' int8 step; `report` receives the "range_search" and
// "bias_correction" entries of the report's "calibration".
struct Int8Steps {
  std::string range_search = "output";
  bool bias_correction = true;
};
// `int8_spec` (optional) receives the spec the file was built from (with
// the bias correction's biases), for add_attitude_noise.
std::string quantise_int8(const ModelSpec& spec, const std::string& f32_model_bytes,
                          const std::vector<std::vector<std::uint8_t>>& calibration_frames, Calibration* cal,
                          const Int8Steps& steps, nlohmann::json* report, ModelSpec* int8_spec = nullptr);

// The first min(window, frames) frames of each of the given (validation)
// trajectories, as attitude_noise.h's sequences.
inline constexpr std::int64_t kNoiseWindow = 30;   // frames per sequence
inline constexpr std::uint32_t kNoiseObserved = 10;  // of them, seen by the filter
std::vector<std::vector<const std::uint8_t*>> noise_sequences(const rbd::trainer::Dataset& data,
                                                              const std::vector<std::int64_t>& trajectories,
                                                              std::int64_t window);

// Calibrates a built file's attitude noise on `sequences`
// (attitude_noise.h) and builds it again with it: build(spec) with
// spec.attitude_noise set. Returns the new file; `entry` gets the report's
// "attitude_noise" entry.
std::string add_attitude_noise(const std::string& model_bytes, ModelSpec spec,
                               const std::vector<std::vector<const std::uint8_t*>>& sequences,
                               std::size_t image_bytes, std::uint32_t observe, const std::function<std::string(const ModelSpec&)>& build,
                               nlohmann::json* entry);
// One line per file of the report's "attitude_noise" entry ({"f32": ...,
// "int8": ...}, either may be absent).
void print_attitude_noise(const nlohmann::json& noise);

}  // namespace rbd::exporter
