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
};

// A short, constant, human-readable name ("ok", "not_finite", ...). Never null.
const char* status_name(Status status) noexcept;

inline bool ok(Status status) noexcept { return status == Status::kOk; }

}  // namespace rbd
