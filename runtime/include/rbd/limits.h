// Compile-time limits that bound every loop of the runtime.
#pragma once

#include <cstdint>

namespace rbd {

// Most RK4 sub-steps per output step (a model file may ask for fewer).
inline constexpr std::uint32_t kMaxSubsteps = 1024;

// Most output steps of one rollout call.
inline constexpr std::uint32_t kMaxRolloutSteps = 1u << 20;

// Largest rotation (rad) of the body in one RK4 sub-step that rollout
// integrates, as bounded by check_step_rotation (rbd/dynamics.h; the bound
// exceeds h |omega| by up to the square root of J's anisotropy). Classical
// RK4 is stable on rotations for h |omega| < 2.8; the datasets turn the body
// about 0.07 rad per sub-step. A larger rate comes from frames that are not
// consecutive views of the body or from an encoding that flipped (about
// 2 rad): rollout and estimate_state answer kRateOutOfRange instead of
// integrating it into overflow.
inline constexpr float kMaxStepRotation = 1.5f;

// Model files (checked by load_model before any use).
// The version the exporter writes; load_model reads kOldestModelFormatVersion
// up to it (version 1: no attitude noise).
inline constexpr std::uint32_t kModelFormatVersion = 2;
inline constexpr std::uint32_t kOldestModelFormatVersion = 1;
// The attitude noise a file may carry (rad): finite, in (0, kMaxMeasurementSigma].
inline constexpr float kMaxMeasurementSigma = 1.0f;
inline constexpr std::uint32_t kMaxLayers = 64;             // per network
inline constexpr std::uint32_t kMaxChannels = 1024;
inline constexpr std::uint32_t kMaxSpatial = 1024;          // tensor height or width
inline constexpr std::uint32_t kMaxKernel = 11;
inline constexpr std::uint32_t kMaxUpsample = 8;
inline constexpr std::uint32_t kMaxTensorElements = 1u << 22;
// Int8 accumulators are int32: fan_in * 127 * 255 + |bias| must stay below
// 2^31, so fan-in is at most 65535 (and the verifier checks the bias).
inline constexpr std::uint32_t kMaxFanIn = 65535;
inline constexpr std::uint32_t kMaxImageSide = 1024;
inline constexpr std::uint32_t kMaxImageChannels = 4;
// FlatBuffers verifier limits: nesting depth and number of tables.
inline constexpr std::uint32_t kMaxFlatbufferDepth = 16;
inline constexpr std::uint32_t kMaxFlatbufferTables = 4096;

}  // namespace rbd
