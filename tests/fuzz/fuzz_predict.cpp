// libFuzzer harness: prediction. Six fixed tiny models (tiny_models.h,
// built at start-up, microseconds per call) with fuzzed frames, states and
// rotations.
//
// Input layout (missing bytes read as zero):
//   [0]      model (mod 6): 0 small.int8, 1 small.f32, 2 mini.int8,
//            3 mini.f32, 4 small.int8 without a decoder, 5 mini.f32
//            without a decoder (images 4x4x3 for small, 8x8x3 for mini)
//   [1]      flags: bits 0-1 frame size (0, 1 exact; 2 short; 3 long by [2]),
//            bit 2 second frame = first, bit 3 rollout capacity one short,
//            bit 4 decode buffer of the wrong size (by [2]; bit 6 long,
//            else short), bit 5 decode the estimated rotation rather than
//            bytes [32, 68)
//   [2]      size error in bytes for the mismatch cases (1 + value)
//   [3]      rollout steps (mod 65; 0 must be refused)
//   [4, 32)  initial state for rollout: q (w, x, y, z), pi (x, y, z), raw float bits
//   [32, 68) rotation for decode, 9 raw floats, row-major
//   [68, ..) frame t then frame t+1, H*W*C bytes each (zero padded)
//
// The property: every call returns one of its documented statuses, a size
// mismatch is always kImageMismatch, a short output buffer kBufferTooSmall
// with nothing written, and kOk outputs are finite (R orthonormal, q unit;
// identical frames give omega = pi = 0 exactly).
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <vector>

#include "fuzz_common.h"
#include "rbd/model.h"
#include "rbd/predictor.h"
#include "rbd/status.h"
#include "tiny_models.h"

namespace {

using rbd::Status;
using rbd_fuzz::Geometry;

struct TinySpec {
  Geometry geometry;
  bool int8;
  bool decoder;
};
constexpr int kModels = 6;
constexpr TinySpec kSpecs[kModels] = {
    {Geometry::kSmall, true, true},  {Geometry::kSmall, false, true}, {Geometry::kMini, true, true},
    {Geometry::kMini, false, true},  {Geometry::kSmall, true, false}, {Geometry::kMini, false, false},
};

constexpr std::size_t kMaxModelBytes = 16u * 1024u;
alignas(16) std::uint8_t g_model_bytes[kModels][kMaxModelBytes];
rbd::Model g_models[kModels];
alignas(16) std::uint8_t g_arena[kModels][4 * 1024];
rbd::Predictor g_predictors[kModels];

constexpr std::size_t kHeader = 68;
constexpr std::uint32_t kMaxSteps = 64;

float read_float(const std::uint8_t* data, std::size_t size, std::size_t at) {
  std::uint8_t b[4] = {0, 0, 0, 0};
  for (std::size_t i = 0; i < 4u; ++i) {
    if (at + i < size) {
      b[i] = data[at + i];
    }
  }
  float f = 0.0f;
  std::memcpy(&f, b, sizeof f);
  return f;
}

// An exactly sized heap copy of bytes [from, from + n) of the input, zero padded.
std::unique_ptr<std::uint8_t[]> frame(const std::uint8_t* data, std::size_t size, std::size_t from, std::size_t n) {
  std::unique_ptr<std::uint8_t[]> f(new std::uint8_t[n == 0u ? 1u : n]);
  std::memset(f.get(), 0, n);
  if (from < size) {
    const std::size_t have = size - from < n ? size - from : n;
    std::memcpy(f.get(), data + from, have);
  }
  return f;
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  for (int i = 0; i < kModels; ++i) {
    const TinySpec& spec = kSpecs[i];
    const std::vector<std::uint8_t> bytes = rbd_fuzz::make_tiny_model(spec.geometry, spec.int8, spec.decoder);
    RBD_FUZZ_CHECK(bytes.size() <= kMaxModelBytes, "a tiny model above 16 kB");
    std::memcpy(g_model_bytes[i], bytes.data(), bytes.size());
    RBD_FUZZ_CHECK(rbd::load_model(g_model_bytes[i], bytes.size(), &g_models[i]) == Status::kOk,
                   "a tiny model does not load");
    RBD_FUZZ_CHECK(g_predictors[i].init(g_models[i], g_arena[i], sizeof g_arena[i]) == Status::kOk,
                   "a tiny model needs a larger arena");
  }
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::uint8_t at0 = size > 0u ? data[0] : 0u;
  const std::uint8_t flags = size > 1u ? data[1] : 0u;
  const std::size_t error = 1u + (size > 2u ? data[2] : 0u);
  const std::uint32_t steps = (size > 3u ? data[3] : 0u) % (kMaxSteps + 1u);
  const int index = at0 % kModels;
  const rbd::Model& model = g_models[index];
  rbd::Predictor& predictor = g_predictors[index];
  const std::size_t n = static_cast<std::size_t>(model.image_height) * model.image_width * model.image_channels;

  // Frames, possibly of the wrong size.
  const unsigned size_mode = flags & 3u;
  std::size_t passed = n;
  if (size_mode == 2u) {
    passed = error < n ? n - error : 0u;
  } else if (size_mode == 3u) {
    passed = n + error;
  }
  const bool same = (flags & 4u) != 0u;
  std::unique_ptr<std::uint8_t[]> f0 = frame(data, size, kHeader, passed);
  std::unique_ptr<std::uint8_t[]> f1 = frame(data, size, same ? kHeader : kHeader + n, passed);
  rbd::EstimatedState est{};
  const Status es = predictor.estimate_state(f0.get(), f1.get(), passed, &est);
  if (passed != n) {
    RBD_FUZZ_CHECK(es == Status::kImageMismatch, "estimate_state accepted a wrongly sized image");
  } else {
    RBD_FUZZ_CHECK(rbd_fuzz::estimate_status(es), "estimate_state returned an undocumented status");
  }
  if (es == Status::kOk) {
    rbd_fuzz::check_estimate(est);
    if (same) {
      RBD_FUZZ_CHECK(est.omega_body.x == 0.0f && est.omega_body.y == 0.0f && est.omega_body.z == 0.0f &&
                         est.pi_body.x == 0.0f && est.pi_body.y == 0.0f && est.pi_body.z == 0.0f,
                     "identical frames gave a non-zero omega or pi");
    }
  }

  // Rollout from the fuzzed state (NaN, Inf, zero and huge bit patterns included).
  rbd::RigidBodyState initial{{read_float(data, size, 4), read_float(data, size, 8), read_float(data, size, 12),
                               read_float(data, size, 16)},
                              {read_float(data, size, 20), read_float(data, size, 24), read_float(data, size, 28)}};
  const bool short_capacity = (flags & 8u) != 0u && steps > 0u;
  const std::uint32_t capacity = short_capacity ? steps - 1u : steps;
  rbd::RigidBodyState out[kMaxSteps];
  std::memset(out, 0xA5, sizeof out);
  const Status rs = predictor.rollout(initial, steps, out, capacity);
  if (steps == 0u) {
    RBD_FUZZ_CHECK(rs == Status::kInvalidArgument, "rollout of zero steps not refused");
  } else if (short_capacity) {
    RBD_FUZZ_CHECK(rs == Status::kBufferTooSmall, "rollout into a short buffer not refused");
    const auto* raw = reinterpret_cast<const std::uint8_t*>(out);
    for (std::size_t i = 0; i < sizeof out; ++i) {
      RBD_FUZZ_CHECK(raw[i] == 0xA5u, "rollout refused a short buffer but wrote to it");
    }
  } else {
    RBD_FUZZ_CHECK(rbd_fuzz::rollout_status(rs) && rs != Status::kNonPositiveTimeStep,
                   "rollout returned an undocumented status");
  }
  if (rs == Status::kOk) {
    rbd_fuzz::check_rollout(out, steps);
  }
  if (es == Status::kOk && steps > 0u) {
    const Status r2 = predictor.rollout(est.state(), steps, out, steps);
    RBD_FUZZ_CHECK(rbd_fuzz::rollout_status(r2) && r2 != Status::kNonPositiveTimeStep,
                   "rollout of an estimated state returned an undocumented status");
    if (r2 == Status::kOk) {
      rbd_fuzz::check_rollout(out, steps);
    }
  }

  // Decode a fuzzed matrix (not necessarily a rotation) or the estimate.
  rbd::Mat3 R{};
  for (int i = 0; i < 9; ++i) {
    R.m[i / 3][i % 3] = read_float(data, size, 32u + 4u * static_cast<std::size_t>(i));
  }
  if ((flags & 32u) != 0u && es == Status::kOk) {
    R = est.inertial_R_body;
  }
  const std::size_t image_bytes = (flags & 16u) != 0u ? (flags & 64u ? n + error : (error < n ? n - error : 0u)) : n;
  std::unique_ptr<std::uint8_t[]> image(new std::uint8_t[image_bytes == 0u ? 1u : image_bytes]);
  const Status ds = predictor.decode(R, image.get(), image_bytes);
  if (!model.has_decoder) {
    RBD_FUZZ_CHECK(ds == Status::kNoDecoder, "decode without a decoder did not say so");
  } else if (image_bytes != n) {
    RBD_FUZZ_CHECK(ds == Status::kImageMismatch, "decode accepted a wrongly sized image");
  } else {
    RBD_FUZZ_CHECK(ds == Status::kOk || ds == Status::kNotFinite, "decode returned an undocumented status");
    RBD_FUZZ_CHECK((ds == Status::kOk) == rbd_fuzz::finite(R), "decode: kNotFinite exactly when R is not finite");
  }
  RBD_FUZZ_CHECK(predictor.arena_used_bytes() <= rbd::required_arena_bytes(model), "arena use above required_arena_bytes");
  return 0;
}
