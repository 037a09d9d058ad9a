// libFuzzer harness: the input bytes are a model file (.rbdm).
//
// The property: load_model never reads outside the buffer and either
// rejects the file with a model status or accepts it; an accepted model
// runs through init, estimate_state, rollout and decode without a crash,
// undefined behaviour, a leak or an out-of-arena access (every buffer is a
// heap block of exactly the size the runtime is given, so AddressSanitizer
// sees any overrun), every call returns a documented status, and kOk
// outputs are finite, R orthonormal and q unit.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>

#include "fuzz_common.h"
#include "rbd/limits.h"
#include "rbd/model.h"
#include "rbd/predictor.h"
#include "rbd/rbd.h"
#include "rbd/status.h"
#include "rbd_model_generated.h"

namespace {

using rbd::Status;

// The largest arena a verified model can need: two ping-pong buffers of
// kMaxTensorElements elements of 4 bytes (float32, or an int8 network's
// float output).
constexpr std::size_t kMaxArenaBytes = 2u * 4u * static_cast<std::size_t>(rbd::kMaxTensorElements);

// Inputs whose networks would take longer than this many elementary
// operations are verified only (a verified model may ask for up to 64
// layers on 2^22-element tensors, minutes per run under the sanitizers).
constexpr std::uint64_t kMaxOperations = std::uint64_t{1} << 25;

bool is_model_status(Status s) {
  switch (s) {
    case Status::kModelBufferInvalid:
    case Status::kModelIdentifier:
    case Status::kModelMalformed:
    case Status::kModelVersion:
    case Status::kModelShapes:
    case Status::kModelParameters:
    case Status::kModelQuantisation:
    case Status::kModelInertia:
    case Status::kModelIntegrator:
    case Status::kModelLimits:
      return true;
    default:
      return false;
  }
}

std::uint64_t elements(const rbd::schema::Shape& s) {
  return static_cast<std::uint64_t>(s.channels()) * s.height() * s.width();
}

// Operations of one run of a verified network (MACs from the plan plus the
// layers the plan does not count).
std::uint64_t operations(const rbd::schema::Network* net, const rbd::NetworkPlan& plan) {
  std::uint64_t ops = plan.macs + plan.input_elements;
  for (const rbd::schema::Layer* layer : *net->layers()) {
    const std::uint64_t n = elements(*layer->output_shape());
    if (const auto* p = layer->params_as_MaxPool2d()) {
      ops += n * p->size() * p->size();
    } else if (layer->params_type() == rbd::schema::LayerParams::Activation) {
      ops += 16u * n;  // exp
    } else {
      ops += n;
    }
  }
  return ops;
}

void fill_frame(std::uint8_t* f, std::size_t n, std::uint32_t seed) {
  std::uint32_t x = seed;
  for (std::size_t i = 0; i < n; ++i) {
    x = x * 1664525u + 1013904223u;
    f[i] = static_cast<std::uint8_t>(x >> 24);
  }
}

void run_model(const rbd::Model& model) {
  const std::size_t need = rbd::required_arena_bytes(model);
  RBD_FUZZ_CHECK(need > 0u && need <= kMaxArenaBytes, "required_arena_bytes outside (0, limits]");
  RBD_FUZZ_CHECK(need % 4u == 0u, "required_arena_bytes not a multiple of 4");
  const auto* root = static_cast<const rbd::schema::Model*>(model.root);
  std::uint64_t ops = 2u * operations(root->encoder(), model.encoder);
  if (model.has_decoder) {
    ops += 2u * operations(root->decoder(), model.decoder);
  }
  if (ops > kMaxOperations) {
    return;
  }
  std::unique_ptr<std::uint8_t[]> arena(new std::uint8_t[need]);
  rbd::Predictor predictor;
  // One byte short (rounded to alignment) must be refused, not used.
  RBD_FUZZ_CHECK(predictor.init(model, arena.get(), need - 1u) == Status::kArenaTooSmall,
                 "init accepted an arena below required_arena_bytes");
  rbd::EstimatedState est{};
  RBD_FUZZ_CHECK(predictor.estimate_state(nullptr, nullptr, 0u, &est) == Status::kNotInitialised,
                 "failed init left the predictor usable");
  RBD_FUZZ_CHECK(predictor.init(model, arena.get(), need) == Status::kOk, "init with required_arena_bytes failed");

  const std::size_t image_bytes =
      static_cast<std::size_t>(model.image_height) * model.image_width * model.image_channels;
  std::unique_ptr<std::uint8_t[]> f0(new std::uint8_t[image_bytes]);
  std::unique_ptr<std::uint8_t[]> f1(new std::uint8_t[image_bytes]);
  fill_frame(f0.get(), image_bytes, 1u);
  std::memcpy(f1.get(), f0.get(), image_bytes);
  for (std::size_t i = 0; i < image_bytes; i += 7u) {
    f1[i] = static_cast<std::uint8_t>(f1[i] + 9u);
  }

  const Status st = predictor.estimate_state(f0.get(), f1.get(), image_bytes, &est);
  RBD_FUZZ_CHECK(st == Status::kOk || st == Status::kZeroNorm || st == Status::kParallelVectors ||
                     st == Status::kNotFinite,
                 "estimate_state returned an undocumented status");
  RBD_FUZZ_CHECK(predictor.estimate_state(f0.get(), f1.get(), image_bytes - 1u, &est) == Status::kImageMismatch,
                 "estimate_state accepted a short image");

  rbd::Mat3 R = rbd::identity();
  if (st == Status::kOk) {
    rbd_fuzz::check_estimate(est);
    R = est.inertial_R_body;
    constexpr std::uint32_t kSteps = 4;
    rbd::RigidBodyState out[kSteps];
    const Status rs = predictor.rollout(est.state(), kSteps, out, kSteps);
    RBD_FUZZ_CHECK(rs == Status::kOk || rs == Status::kNotFinite || rs == Status::kZeroNorm ||
                       rs == Status::kNonPositiveTimeStep,
                   "rollout returned an undocumented status");
    if (rs == Status::kOk) {
      rbd_fuzz::check_rollout(out, kSteps);
    }
    RBD_FUZZ_CHECK(predictor.rollout(est.state(), kSteps, out, kSteps - 1u) == Status::kBufferTooSmall,
                   "rollout wrote past its capacity");
  }

  std::unique_ptr<std::uint8_t[]> image(new std::uint8_t[image_bytes]);
  const Status ds = predictor.decode(R, image.get(), image_bytes);
  if (model.has_decoder) {
    RBD_FUZZ_CHECK(ds == Status::kOk, "decode of a finite rotation failed");
  } else {
    RBD_FUZZ_CHECK(ds == Status::kNoDecoder, "decode without a decoder did not say so");
  }
  RBD_FUZZ_CHECK(predictor.arena_used_bytes() <= need, "predictor used more arena than required_arena_bytes");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // An exactly sized heap copy: operator new[] is 16-byte aligned, and any
  // read past the end is an AddressSanitizer report.
  std::unique_ptr<std::uint8_t[]> bytes(new std::uint8_t[size == 0u ? 1u : size]);
  if (size > 0u) {
    std::memcpy(bytes.get(), data, size);
  }
  rbd::Model model{};
  rbd::ModelCheck why{};
  const Status st = rbd::load_model(bytes.get(), size, &model, &why);
  RBD_FUZZ_CHECK(st == Status::kOk || is_model_status(st), "load_model returned a non-model status");
  RBD_FUZZ_CHECK(why.status == st && why.reason != nullptr, "ModelCheck does not match the status");
  RBD_FUZZ_CHECK(rbd::status_name(st) != nullptr, "status_name returned null");

  // The C API gives the same answer.
  rbd_model c_model;
  RBD_FUZZ_CHECK(rbd_model_load(&c_model, bytes.get(), size) == static_cast<rbd_status>(st),
                 "rbd_model_load disagrees with load_model");

  // A misaligned buffer is refused before it is read.
  if (size > 8u) {
    rbd::Model unaligned{};
    RBD_FUZZ_CHECK(rbd::load_model(bytes.get() + 1, size - 1u, &unaligned) == Status::kModelBufferInvalid,
                   "load_model accepted a misaligned buffer");
  }

  if (st == Status::kOk) {
    run_model(model);
  }
  return 0;
}
