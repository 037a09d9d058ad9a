// XNNPACK (operator API, one thread, batch 1) running a model file's encoder
// and decoder from the file's own weights, beside the flight runtime: the
// comparison rbd-bench times and xnnpack_agreement checks
// (docs/performance.md, "Against XNNPACK").
//
// Each layer of the file becomes one XNNPACK operator (NHWC tensors, one
// buffer per layer output, set up once):
//
//   layer            float32 file                    int8 file
//   Conv2d           convolution2d_nhwc_f32          convolution2d_nhwc_qc8 (per-channel)
//   Dense            fully_connected_nc_f32          convolution2d_nhwc_qc8, kernel = input H x W
//                                                    (this XNNPACK has no per-channel fully-connected)
//   Dense, latent    -                               convert_nc_qs8_f32 + fully_connected_nc_f32
//   Activation Elu   elu_nc_f32                      elu_nc_qs8
//   MaxPool2d        max_pooling2d_nhwc_f32          max_pooling2d_nhwc_s8
//   Upsample         2 x factor copies: copy_nc_x32  copy_nc_x8
//                    (columns repeated by strided copies into a scratch tensor, then
//                    its rows; this XNNPACK has no nearest-neighbour resize), or
//                    (Upsampling::kDeconvolution) deconvolution2d_nhwc_f32 / _qs8,
//                    depthwise, kernel = stride = factor, weights 1, bias 0; both exact
//   ChannelAffine    convolution2d_nhwc_f32          convolution2d_nhwc_qc8
//                    (depthwise 1x1)
//
// A dense layer reads its input flattened in CHW order: its weights are
// permuted to read NHWC; a dense output viewed as C x H x W (the decoder's
// 512 -> 32 x 4 x 4) has its rows permuted to write NHWC.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "rbd/model.h"
#include "rbd/network.h"
#include "rbd/predictor.h"

namespace rbd::bench::xnn {

// xnn_initialize once; false (and *why) if XNNPACK cannot run here.
bool initialize(std::string* why);

class Network;

// How nearest-neighbour up-sampling is built (both give our values exactly).
enum class Upsampling { kCopies, kDeconvolution };

// One network of a model file as an XNNPACK operator chain.
class XnnNetwork {
 public:
  // Builds the chain for `network` of `model` (which must outlive it).
  // nullptr and *why when a layer has no XNNPACK counterpart here.
  static std::unique_ptr<XnnNetwork> build(const rbd::Model& model, rbd::NetworkId network, std::string* why,
                                           Upsampling upsampling = Upsampling::kCopies);
  ~XnnNetwork();
  XnnNetwork(const XnnNetwork&) = delete;
  XnnNetwork& operator=(const XnnNetwork&) = delete;

  // The input tensor (NHWC; float or int8 per the model) and the output
  // (NHWC; float for a float32 model and for the int8 encoder's latent).
  void* input() noexcept;
  const void* output() const noexcept;
  bool run() noexcept;                    // the whole chain
  bool run_layer(std::size_t i) noexcept;  // layer i alone, on its input buffer
  std::size_t layers() const noexcept;
  void* layer_input(std::size_t i) noexcept;
  const void* layer_output(std::size_t i) const noexcept;
  const char* layer_op(std::size_t i) const noexcept;  // the XNNPACK operator(s), for reports

 private:
  XnnNetwork() = default;
  std::unique_ptr<Network> net_;
};

// Encoder and decoder of one model file, with the same pre- and
// post-processing as rbd::Predictor (image bytes -> network input, the
// latent -> rotation by the runtime's s2s2_to_rotation, the rotation's
// columns -> decoder input, the output -> pixels).
struct XnnModel {
  const rbd::Model* model = nullptr;
  std::unique_ptr<XnnNetwork> encoder, decoder;
  std::string error;  // empty when usable
  explicit XnnModel(const rbd::Model& m, Upsampling upsampling = Upsampling::kCopies);
  bool encode(const std::uint8_t* image, rbd::Mat3* R, float latent[6] = nullptr) noexcept;
  bool decode(const rbd::Mat3& R, std::uint8_t* image) noexcept;
  // Both frames encoded by XNNPACK; the rate, quaternion and momentum as
  // Predictor::estimate_state computes them (the runtime's functions).
  bool estimate_state(const std::uint8_t* f0, const std::uint8_t* f1, rbd::EstimatedState* s) noexcept;
};

// The layer-by-layer agreement of an XNNPACK chain with the runtime's
// run_network: every layer fed the runtime's own input to that layer.
struct LayerAgreement {
  std::string name, op;
  std::uint32_t elements = 0;
  bool int8 = false;           // int8 output (else float)
  double max_abs_diff = 0;     // float: max |xnn - ours|; int8: max |q_xnn - q_ours| in quanta
  double max_abs_ours = 0;     // float: max |ours|
  double rel = 0;              // float: max_abs_diff / max_abs_ours
  std::uint32_t differing = 0; // elements not bit-identical
  int table_differing = -1;    // int8 ELU / sigmoid: entries of XNNPACK's table (all 256 inputs) != ours; -1 n/a
  bool ok = false;
};
struct NetworkAgreement {
  std::string network;                // "encoder" / "decoder"
  std::vector<LayerAgreement> layers;
  // The whole chain on the same network input (no per-layer re-feeding).
  double chain_max_abs_diff = 0, chain_rel = 0;
  std::uint32_t chain_differing = 0;
  bool ok = false;  // every layer within tolerance
};
// Tolerances: float max|xnn - ours| <= kFloatRel * max|ours| per layer
// output; int8 within one quantum.
inline constexpr double kFloatRel = 1e-5;
inline constexpr int kInt8Quanta = 1;

// The encoder on `image` (H x W x C bytes) and the decoder on the rotation
// the runtime's encoder gives it. Empty and *why on failure.
std::vector<NetworkAgreement> check_agreement(rbd::Predictor& predictor, const rbd::Model& model, XnnModel& xm,
                                              const std::uint8_t* image, std::string* why);
// Time per layer, median over `reps` runs of the whole network (clock read
// between layers, the runtime's through run_network's observer), on the
// inputs check_agreement uses.
struct LayerTimes {
  std::string network;
  std::vector<std::string> names, ops;
  std::vector<double> runtime_ns, xnnpack_ns;
};
std::vector<LayerTimes> time_layers(rbd::Predictor& predictor, const rbd::Model& model, XnnModel& xm,
                                    const std::uint8_t* image, int reps, std::string* why);
std::string format_layer_times(const std::vector<LayerTimes>& t);

// Printable table of check_agreement's result.
std::string format_agreement(const std::vector<NetworkAgreement>& a);

}  // namespace rbd::bench::xnn
