// The flight runtime side of the benchmarks: a model file in a 4-byte
// aligned buffer, its Predictor and arena, and the operations that are timed.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "rbd/predictor.h"

namespace rbd::bench {

inline constexpr std::uint32_t kRolloutSteps = 30;

struct RuntimeModel {
  std::vector<std::uint32_t> words;  // the model bytes, 4-byte aligned
  std::size_t bytes = 0;
  rbd::Model model{};
  std::vector<std::uint32_t> arena;
  rbd::Predictor predictor;
  std::string error;  // empty when usable
  explicit RuntimeModel(const std::string& file_bytes);
  RuntimeModel(const RuntimeModel&) = delete;
  RuntimeModel& operator=(const RuntimeModel&) = delete;
};

// Reads a whole file; throws std::runtime_error if it cannot.
std::string read_file(const std::string& path);

// The benchmarked path: two frames -> state -> kRolloutSteps attitudes.
// Returns false on a runtime error.
bool full_path(RuntimeModel& rt, const std::uint8_t* f0, const std::uint8_t* f1, std::size_t image_bytes,
               rbd::RigidBodyState out[kRolloutSteps]);

// VmHWM / VmRSS of this process in kB (from /proc/self/status), -1 if unknown.
long proc_status_kb(const char* field);

}  // namespace rbd::bench
