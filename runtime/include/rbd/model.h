// Loading and verifying a model file (.rbdm, FlatBuffers, docs/model-format.md).
//
//   rbd::Model model;
//   rbd::ModelCheck why;
//   if (rbd::load_model(bytes, size, &model, &why) != rbd::Status::kOk) { ... why.reason ... }
//   std::size_t arena = rbd::required_arena_bytes(model);
//
// load_model never reads outside [bytes, bytes + size): the FlatBuffers
// Verifier (with depth and table limits) runs first, then semantic checks of
// every layer, the quantisation, J, and the integrator settings. The Model
// refers into the caller's buffer, which must stay alive and unchanged.
#pragma once

#include <cstddef>
#include <cstdint>

#include "rbd/dynamics.h"
#include "rbd/status.h"

namespace rbd {

enum class NumberType : std::uint8_t { kFloat32 = 0, kInt8 = 1 };

// Where a loading failure was found. `reason` is a constant string.
struct ModelCheck {
  Status status;
  std::int32_t network;  // 0 encoder, 1 decoder, -1 elsewhere
  std::int32_t layer;    // layer index, -1 if not a layer
  const char* reason;
};

// Execution plan of one network: ping-pong buffer sizes in elements.
struct NetworkPlan {
  std::uint32_t layer_count;
  std::uint32_t input_elements;
  std::uint32_t output_elements;
  std::uint32_t buffer_elements[2];
  std::uint32_t output_buffer;  // which buffer holds the output
  bool float_output;            // int8 network whose last layer outputs float32
  std::uint64_t macs;           // multiply-accumulates of one run
  std::uint32_t parameters;     // weights + biases
};

struct Model {
  const void* root;  // the verified rbd.schema.Model inside the caller's buffer
  std::size_t file_bytes;
  NumberType number_type;
  std::uint32_t image_height;
  std::uint32_t image_width;
  std::uint32_t image_channels;
  bool has_decoder;
  NetworkPlan encoder;
  NetworkPlan decoder;
  Inertia inertia;
  IntegratorConfig integrator;
  // The encoder's attitude noise the exporter calibrated (rad, 1 sigma per
  // axis; the file's attitude_noise); 0 where the file has none (version 1,
  // or an exporter that did not calibrate it).
  float measurement_sigma;
  std::size_t arena_bytes;
};

// `bytes` must be 4-byte aligned. `check` (optional) says where a failure is.
Status load_model(const std::uint8_t* bytes, std::size_t size, Model* model, ModelCheck* check = nullptr) noexcept;

// Arena bytes the Predictor needs for this model (both ping-pong buffers of
// the larger network, 4-byte aligned).
std::size_t required_arena_bytes(const Model& model) noexcept;

}  // namespace rbd
