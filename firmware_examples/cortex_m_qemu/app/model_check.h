// The model-prediction check of the firmware: the committed int8 test model
// and frames (linked in as constant data) go through the flight predictor —
// load and verify, estimate the state from two frames, roll out 30 states,
// decode 30 images — and the FNV-1a 64 hash of the exact-hex dump
// (rbd/prediction_dump.h, the format of `rbd-predict --dump`) is compared
// with the value the host computed from the same model.
#pragma once

#include <cstddef>
#include <cstdint>

#include "golden/golden_runtime.h"

namespace rbd_firmware {

inline constexpr std::uint32_t kModelCheckStates = 30;

// `arena`: static memory of `arena_bytes` (4-byte aligned), shared with the
// runtime checks' workspace, which are done by then.
rbd_golden::Outcome model_prediction_hash(std::uint8_t* arena, std::size_t arena_bytes) noexcept;

}  // namespace rbd_firmware
