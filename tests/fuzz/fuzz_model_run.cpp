// libFuzzer harness: model execution. The input bytes are a model file
// (.rbdm); it is verified as in fuzz_model_load, and a model that verifies
// runs.
//
// The property: an accepted model runs through init, estimate_state,
// rollout and decode without a crash, undefined behaviour, a leak or an
// out-of-arena access (every buffer is a heap block of exactly the size the
// runtime is given, so AddressSanitizer sees any overrun); init refuses an
// arena one byte short, every call returns a documented status, a short
// image or rollout buffer is refused, and kOk outputs are finite, R
// orthonormal and q unit with w >= 0; arena use stays within
// required_arena_bytes.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>

#include "fuzz_common.h"
#include "rbd/model.h"
#include "rbd/predictor.h"
#include "rbd/status.h"
#include "rbd_model_generated.h"

namespace {

using rbd::Status;

// Inputs whose networks would take longer than this many elementary
// operations are verified only (a verified model may ask for up to 64
// layers on 2^22-element tensors, minutes per run under the sanitizers).
// The committed paper-size models (about 12 M each) still run.
constexpr std::uint64_t kMaxOperations = std::uint64_t{1} << 25;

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
  RBD_FUZZ_CHECK(rbd_fuzz::estimate_status(st), "estimate_state returned an undocumented status");
  RBD_FUZZ_CHECK(predictor.estimate_state(f0.get(), f1.get(), image_bytes - 1u, &est) == Status::kImageMismatch,
                 "estimate_state accepted a short image");

  rbd::Mat3 R = rbd::identity();
  if (st == Status::kOk) {
    rbd_fuzz::check_estimate(est);
    R = est.inertial_R_body;
    constexpr std::uint32_t kSteps = 4;
    rbd::RigidBodyState out[kSteps];
    const Status rs = predictor.rollout(est.state(), kSteps, out, kSteps);
    RBD_FUZZ_CHECK(rbd_fuzz::rollout_status(rs), "rollout returned an undocumented status");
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
  rbd_fuzz::LoadedModel loaded;
  rbd_fuzz::load_and_check(data, size, &loaded);
  if (loaded.status == Status::kOk) {
    run_model(loaded.model);
  }
  return 0;
}
