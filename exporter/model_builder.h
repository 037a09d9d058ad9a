// Builds .rbdm model files from float networks: BatchNorm folding,
// calibration, int8 per-channel quantisation and the FlatBuffer writer.
// Host code (exceptions on errors); independent of LibTorch, so the same
// path serves the trainer's checkpoints and the tests' synthetic models.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "calibration.h"

namespace rbd::exporter {

inline constexpr const char* kExporterVersion = "1.0.0";

enum class LayerType { kConv2d, kDense, kMaxPool2d, kUpsample, kActivation, kChannelAffine };

struct TensorShape {
  std::uint32_t channels = 0, height = 0, width = 0;
  std::uint64_t elements() const { return static_cast<std::uint64_t>(channels) * height * width; }
  bool operator==(const TensorShape& o) const {
    return channels == o.channels && height == o.height && width == o.width;
  }
};

struct FloatLayer {
  LayerType type = LayerType::kDense;
  std::string name;
  // kConv2d: weights OIHW; kDense: weights [out][in]; kChannelAffine:
  // weights = per-channel scale, bias = per-channel offset (in_channels of them).
  std::uint32_t in_channels = 0, out_channels = 0, kernel = 0, stride = 1, padding = 0;
  std::uint32_t in_features = 0, out_features = 0;
  std::vector<float> weights, bias;
  // kMaxPool2d / kUpsample.
  std::uint32_t pool_size = 2, pool_stride = 2, factor = 2;
  // kActivation.
  Activation activation = Activation::kIdentity;
  float alpha = 1.0f;
  // For kDense: the CHW shape its output is viewed as (default: (out, 1, 1)).
  std::optional<TensorShape> output_view;
};

struct FloatNetwork {
  TensorShape input;
  std::vector<FloatLayer> layers;
};

// Output shape of every layer (throws std::invalid_argument on inconsistency).
std::vector<TensorShape> infer_shapes(const FloatNetwork& net);

// Per-channel batch normalisation y = gamma (x - mean) / sqrt(var + eps) + beta.
struct BatchNorm {
  std::vector<double> gamma, beta, mean, var;
  double eps = 1e-5;
};

// The same normalisation as a kChannelAffine layer (for a BatchNorm that
// cannot be folded exactly, e.g. before a zero-padded convolution).
FloatLayer batchnorm_as_affine(const BatchNorm& bn, const std::string& name);

// Folds a BatchNorm whose output feeds `next` into next's weights and bias
// (exact for dense layers and for unpadded convolutions, whose inputs are
// never zero padding): W'[o][c..] = W[o][c..] s_c, b'[o] = b[o] + sum W[o][c..] t_c,
// with s_c = gamma_c / sqrt(var_c + eps), t_c = beta_c - mean_c s_c. For a
// dense layer after a CHW tensor, channel c covers `spatial` consecutive inputs.
void fold_batchnorm_into_next(const BatchNorm& bn, std::uint32_t spatial, FloatLayer* next);

// The encoder's attitude noise a file stores (schema AttitudeNoise;
// attitude_noise.h calibrates it).
struct AttitudeNoiseSpec {
  float measurement_sigma = 0.0f;  // rad, 1 sigma per axis
  std::uint32_t residuals = 0;     // encoded frames it was chosen on
  std::uint32_t window = 0;        // frames per validation sequence
  std::uint32_t observed = 0;      // of them, the frames the filter saw before predicting the others
};

struct ModelSpec {
  FloatNetwork encoder;
  std::optional<FloatNetwork> decoder;
  Eigen::Matrix3d J = Eigen::Matrix3d::Identity();
  // J^-1 as a file stores it (row-major), where the spec was read from one
  // (model_reader.h); otherwise J^-1 is computed from J.
  std::optional<std::array<float, 9>> stored_J_inv;
  double dt = 1e-3;
  std::uint32_t substeps = 1;
  std::uint32_t image_height = 28, image_width = 28, image_channels = 3;
  // Int8 models: the encoder's last (dense) layer outputs float32 from its
  // int32 accumulators, so the latent 6-vector is not rounded to 256 levels
  // (the two-frame angular velocity divides latent differences by dt).
  bool float_latent = true;
  // Provenance.
  std::string body, dataset, dataset_hash, run, checkpoint, notes;
  // The file's own attitude noise (a file carries none where this is empty).
  std::optional<AttitudeNoiseSpec> attitude_noise;
};

// Activation ranges seen on calibration inputs: for each network, [min, max]
// of its input and of every layer's output.
struct Range {
  double min = 0.0, max = 0.0;
  bool seen = false;
  void add(double v);
};
struct Calibration {
  std::vector<Range> encoder;  // [0] input, [i + 1] layer i
  std::vector<Range> decoder;
  std::size_t frames = 0;
};

// The float32 model file.
std::string build_f32_model(const ModelSpec& spec);

// Runs the float model in the flight runtime over calibration images
// (H x W x C uint8 each) and records min/max of every tensor; the decoder
// sees the rotations the encoder gives those images. Methods other than
// min/max run a second pass and narrow each layer output's range
// (calibration.h); the networks' inputs keep their whole range.
Calibration calibrate(const std::string& f32_model_bytes, const std::vector<std::vector<std::uint8_t>>& images,
                      const CalibrationOptions& options = {});

// The int8 model file: weights symmetric per output channel, activations
// asymmetric per tensor from the calibration ranges (docs/model-format.md).
std::string build_int8_model(const ModelSpec& spec, const Calibration& calibration);

// Quantisation helpers, exposed for tests.
struct QuantParams {
  float scale;
  std::int32_t zero_point;
};
QuantParams choose_quant(const Range& r);  // range widened to include 0
// m = M 2^-shift with M in [2^30, 2^31); throws if shift leaves [1, 62].
void quantize_multiplier(double m, std::int32_t* multiplier, std::uint32_t* shift);

}  // namespace rbd::exporter
