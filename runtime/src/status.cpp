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
    case Status::kModelBufferInvalid:
      return "model_buffer_invalid";
    case Status::kModelIdentifier:
      return "model_identifier";
    case Status::kModelMalformed:
      return "model_malformed";
    case Status::kModelVersion:
      return "model_version";
    case Status::kModelShapes:
      return "model_shapes";
    case Status::kModelParameters:
      return "model_parameters";
    case Status::kModelQuantisation:
      return "model_quantisation";
    case Status::kModelInertia:
      return "model_inertia";
    case Status::kModelIntegrator:
      return "model_integrator";
    case Status::kModelLimits:
      return "model_limits";
    case Status::kArenaTooSmall:
      return "arena_too_small";
    case Status::kNoDecoder:
      return "no_decoder";
    case Status::kImageMismatch:
      return "image_mismatch";
    case Status::kNotInitialised:
      return "not_initialised";
    case Status::kRateOutOfRange:
      return "rate_out_of_range";
  }
  return "unknown_status";
}

}  // namespace rbd
