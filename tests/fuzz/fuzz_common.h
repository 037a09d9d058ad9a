// Shared checks of the fuzz harnesses (tests/fuzz): a failed property
// prints what failed and aborts, which libFuzzer reports as a crash and
// saves the input.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>

#include "rbd/limits.h"
#include "rbd/model.h"
#include "rbd/predictor.h"
#include "rbd/rbd.h"
#include "rbd/status.h"

#define RBD_FUZZ_CHECK(cond, what)                                                \
  do {                                                                            \
    if (!(cond)) {                                                                \
      std::fprintf(stderr, "%s:%d: property failed: %s (%s)\n", __FILE__, __LINE__, \
                   what, #cond);                                                  \
      std::abort();                                                               \
    }                                                                             \
  } while (0)

namespace rbd_fuzz {

inline bool finite(float x) { return std::isfinite(x); }

inline bool finite(const rbd::Mat3& m) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      if (!finite(m.m[r][c])) {
        return false;
      }
    }
  }
  return true;
}

inline bool finite(const rbd::Vec3& v) { return finite(v.x) && finite(v.y) && finite(v.z); }

inline bool finite(const rbd::Quat& q) { return finite(q.w) && finite(q.x) && finite(q.y) && finite(q.z); }

inline bool finite(const rbd::RigidBodyState& s) { return finite(s.inertial_q_body) && finite(s.pi_body); }

// max |R^T R - I| <= tol.
inline bool orthonormal(const rbd::Mat3& R, double tol) {
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      double d = 0.0;
      for (int k = 0; k < 3; ++k) {
        d += static_cast<double>(R.m[k][i]) * static_cast<double>(R.m[k][j]);
      }
      if (std::fabs(d - (i == j ? 1.0 : 0.0)) > tol) {
        return false;
      }
    }
  }
  return true;
}

// kRateOutOfRange: estimate_state and rollout refuse a rate that turns the
// body more than kMaxStepRotation per sub-step (rbd/limits.h).
inline bool rate_out_of_range(rbd::Status s) { return s == rbd::Status::kRateOutOfRange; }

// The statuses estimate_state documents for frames of the right size.
inline bool estimate_status(rbd::Status s) {
  return s == rbd::Status::kOk || s == rbd::Status::kZeroNorm || s == rbd::Status::kParallelVectors ||
         s == rbd::Status::kNotFinite || rate_out_of_range(s);
}

// The statuses rollout documents for valid arguments.
inline bool rollout_status(rbd::Status s) {
  return s == rbd::Status::kOk || s == rbd::Status::kNotFinite || s == rbd::Status::kZeroNorm ||
         s == rbd::Status::kNonPositiveTimeStep || rate_out_of_range(s);
}

inline bool unit(const rbd::Quat& q, double tol) {
  const double n2 = static_cast<double>(q.w) * q.w + static_cast<double>(q.x) * q.x +
                    static_cast<double>(q.y) * q.y + static_cast<double>(q.z) * q.z;
  return std::fabs(std::sqrt(n2) - 1.0) <= tol;
}

// Properties of a successful estimate_state: every output finite, R a
// rotation, q a unit quaternion with w >= 0.
inline void check_estimate(const rbd::EstimatedState& s) {
  RBD_FUZZ_CHECK(finite(s.inertial_R_body), "estimate_state kOk with a non-finite R");
  RBD_FUZZ_CHECK(finite(s.inertial_q_body), "estimate_state kOk with a non-finite q");
  RBD_FUZZ_CHECK(finite(s.omega_body), "estimate_state kOk with a non-finite omega");
  RBD_FUZZ_CHECK(finite(s.pi_body), "estimate_state kOk with a non-finite pi");
  if (!orthonormal(s.inertial_R_body, 1e-4)) {
    const rbd::Mat3& R = s.inertial_R_body;
    std::fprintf(stderr, "R = [%a %a %a; %a %a %a; %a %a %a]\n", R.m[0][0], R.m[0][1], R.m[0][2], R.m[1][0],
                 R.m[1][1], R.m[1][2], R.m[2][0], R.m[2][1], R.m[2][2]);
  }
  RBD_FUZZ_CHECK(orthonormal(s.inertial_R_body, 1e-4), "estimate_state kOk with R not orthonormal");
  RBD_FUZZ_CHECK(unit(s.inertial_q_body, 1e-4), "estimate_state kOk with |q| != 1");
  RBD_FUZZ_CHECK(s.inertial_q_body.w >= 0.0f, "estimate_state kOk with q.w < 0");
}

inline void check_rollout(const rbd::RigidBodyState* out, unsigned n) {
  for (unsigned i = 0; i < n; ++i) {
    RBD_FUZZ_CHECK(finite(out[i]), "rollout kOk with a non-finite state");
    RBD_FUZZ_CHECK(unit(out[i].inertial_q_body, 1e-4), "rollout kOk with |q| != 1");
  }
}

// The largest arena a verified model can need: two ping-pong buffers of
// kMaxTensorElements elements of 4 bytes (float32, or an int8 network's
// float output).
constexpr std::size_t kMaxArenaBytes = 2u * 4u * static_cast<std::size_t>(rbd::kMaxTensorElements);

inline bool is_model_status(rbd::Status s) {
  switch (s) {
    case rbd::Status::kModelBufferInvalid:
    case rbd::Status::kModelIdentifier:
    case rbd::Status::kModelMalformed:
    case rbd::Status::kModelVersion:
    case rbd::Status::kModelShapes:
    case rbd::Status::kModelParameters:
    case rbd::Status::kModelQuantisation:
    case rbd::Status::kModelInertia:
    case rbd::Status::kModelIntegrator:
    case rbd::Status::kModelLimits:
      return true;
    default:
      return false;
  }
}

// The input as a model file, in an exactly sized heap copy (operator new[]
// is 16-byte aligned, and any read past the end is an AddressSanitizer
// report), through load_model and its checks; nothing is run. The copy must
// outlive the model, which points into it.
struct LoadedModel {
  std::unique_ptr<std::uint8_t[]> bytes;
  rbd::Model model{};
  rbd::Status status = rbd::Status::kModelBufferInvalid;
};

// Properties: load_model returns kOk or a model status and fills ModelCheck
// to match, the C API agrees, a misaligned buffer is refused before it is
// read, and an accepted model asks for an arena in (0, kMaxArenaBytes], a
// multiple of 4.
inline void load_and_check(const std::uint8_t* data, std::size_t size, LoadedModel* out) {
  out->bytes.reset(new std::uint8_t[size == 0u ? 1u : size]);
  if (size > 0u) {
    std::memcpy(out->bytes.get(), data, size);
  }
  const std::uint8_t* bytes = out->bytes.get();
  rbd::ModelCheck why{};
  const rbd::Status st = rbd::load_model(bytes, size, &out->model, &why);
  out->status = st;
  RBD_FUZZ_CHECK(st == rbd::Status::kOk || is_model_status(st), "load_model returned a non-model status");
  RBD_FUZZ_CHECK(why.status == st && why.reason != nullptr, "ModelCheck does not match the status");
  RBD_FUZZ_CHECK(rbd::status_name(st) != nullptr, "status_name returned null");

  rbd_model c_model;
  RBD_FUZZ_CHECK(rbd_model_load(&c_model, bytes, size) == static_cast<rbd_status>(st),
                 "rbd_model_load disagrees with load_model");
  if (size > 8u) {
    rbd::Model unaligned{};
    RBD_FUZZ_CHECK(rbd::load_model(bytes + 1, size - 1u, &unaligned) == rbd::Status::kModelBufferInvalid,
                   "load_model accepted a misaligned buffer");
  }
  if (st == rbd::Status::kOk) {
    const std::size_t need = rbd::required_arena_bytes(out->model);
    RBD_FUZZ_CHECK(need > 0u && need <= kMaxArenaBytes, "required_arena_bytes outside (0, limits]");
    RBD_FUZZ_CHECK(need % 4u == 0u, "required_arena_bytes not a multiple of 4");
  }
}

}  // namespace rbd_fuzz
