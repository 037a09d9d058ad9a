#include "rbd/status.h"

namespace rbd {

const char* status_name(Status status) noexcept {
  switch (status) {
    case Status::kOk:
      return "ok";
    case Status::kInvalidArgument:
      return "invalid_argument";
    case Status::kNotFinite:
      return "not_finite";
    case Status::kZeroNorm:
      return "zero_norm";
    case Status::kParallelVectors:
      return "parallel_vectors";
    case Status::kNotPositiveDefinite:
      return "not_positive_definite";
    case Status::kBufferTooSmall:
      return "buffer_too_small";
    case Status::kNonPositiveTimeStep:
      return "non_positive_time_step";
  }
  return "unknown_status";
}

}  // namespace rbd
