// Status codes of the flight runtime. Every fallible call returns one; the
// runtime never throws, never aborts and never writes a NaN where a status
// would tell the caller what went wrong.
#pragma once

#include <cstdint>

namespace rbd {

enum class [[nodiscard]] Status : std::uint8_t {
  kOk = 0,
  kInvalidArgument = 1,     // null pointer, zero count, or a count above a compile-time limit
  kNotFinite = 2,           // NaN or Inf in a float input
  kZeroNorm = 3,            // a vector that must be normalised is (numerically) zero
  kParallelVectors = 4,     // the two S^2 x S^2 vectors are (numerically) parallel
  kNotPositiveDefinite = 5, // an inertia tensor is not symmetric positive definite
  kBufferTooSmall = 6,      // an output buffer holds fewer elements than asked for
  kNonPositiveTimeStep = 7, // dt <= 0
  // Model loading (rbd::load_model): each reason has its own code.
  kModelBufferInvalid = 8,  // null, shorter than a FlatBuffer header, or not 4-byte aligned
  kModelIdentifier = 9,     // the file identifier is not "RBDM"
  kModelMalformed = 10,     // the FlatBuffers verifier rejected it (truncated, bad offsets, too deep)
  kModelVersion = 11,       // unsupported format_version
  kModelShapes = 12,        // layer chain or tensor shapes inconsistent, or wrong input/output size
  kModelParameters = 13,    // missing or wrongly sized weights, biases or tables
  kModelQuantisation = 14,  // bad scale, zero point, multiplier or shift; accumulator could overflow
  kModelInertia = 15,       // J not symmetric positive definite, or J^-1 inconsistent with J
  kModelIntegrator = 16,    // dt not finite and positive, or sub-steps out of range
  kModelLimits = 17,        // a size above the runtime's compile-time limits (rbd/limits.h)
  // Prediction (rbd::Predictor).
  kArenaTooSmall = 18,      // the caller's arena is below required_arena_bytes()
  kNoDecoder = 19,          // decode() on a model without a decoder
  kImageMismatch = 20,      // image byte count differs from the model's H x W x C
  kNotInitialised = 21,     // Predictor used before a successful init()
  kRateOutOfRange = 22,     // the body would turn more than kMaxStepRotation in one RK4 sub-step (rbd/limits.h)
};

// A short, constant, human-readable name ("ok", "not_finite", ...). Never null.
const char* status_name(Status status) noexcept;

inline bool ok(Status status) noexcept { return status == Status::kOk; }

}  // namespace rbd
