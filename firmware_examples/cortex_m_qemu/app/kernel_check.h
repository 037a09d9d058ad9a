// The kernel self-check of the firmware: the int8 convolution and dense
// kernels the target runs (the DSP-extension kernels on a Cortex-M4/M7,
// runtime/src/kernels/arm_dsp.cpp; the portable ones where they decline)
// against the reference kernels, on pseudo-random layers of the paper's
// shapes and of edge-case shapes (odd widths and channel counts, padding up
// to and beyond the kernel, tap counts that are not a multiple of four, a
// single output, stride 2, layers too large for the DSP path). Every output
// byte of every layer goes into the hashes, and so does whether the DSP
// kernel took the layer, which must match the layers it is meant to take.
#pragma once

#include <cstddef>
#include <cstdint>

#include "golden/golden_runtime.h"

namespace rbd_firmware {

// `scratch`: static memory of `scratch_bytes` (4-byte aligned, at least
// 24 KiB), free while the check runs. expected: the hash of the reference
// kernels' outputs; got: the hash of the target's kernels' outputs.
rbd_golden::Check kernel_check(std::uint8_t* scratch, std::size_t scratch_bytes) noexcept;

}  // namespace rbd_firmware
