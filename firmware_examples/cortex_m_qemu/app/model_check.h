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

#ifdef RBD_FIRMWARE_COUNT
// The counting image only (rbd-golden-firmware-count, run under QEMU with
// -icount shift=0): after model_prediction_hash, one encode of frame 0 and
// one decode, with the automatic kernel choice and then with the portable
// kernels, timed by the MPS2 CMSDK timer 0; prints the ticks of each and of
// a calibration loop of 2,000,000 instructions.
void report_instruction_counts() noexcept;
#endif

}  // namespace rbd_firmware
