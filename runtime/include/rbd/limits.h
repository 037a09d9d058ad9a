// Compile-time limits that bound every loop of the runtime.
#pragma once

#include <cstdint>

namespace rbd {

// Most RK4 sub-steps per output step (a model file may ask for fewer).
inline constexpr std::uint32_t kMaxSubsteps = 1024;

// Most output steps of one rollout call.
inline constexpr std::uint32_t kMaxRolloutSteps = 1u << 20;

}  // namespace rbd
