// Layer-level execution of a loaded model's networks, for tools that need
// the intermediate tensors (calibration in the exporter, inspection). The
// Predictor (rbd/predictor.h) is the interface for applications.
#pragma once

#include <cstdint>

#include "rbd/model.h"

namespace rbd {

enum class NetworkId : std::uint8_t { kEncoder = 0, kDecoder = 1 };

// Called after every layer with its output tensor (float* or int8_t*,
// per the model's number type) and element count.
using LayerObserver = void (*)(void* context, std::uint32_t layer, const void* output, std::uint32_t elements);

// Which kernels the networks run, process-wide. Every choice gives the
// same bits (the optional kernels are checked against the reference ones on
// every target): the choice is for measuring, and for applications that
// must not use a CPU extension.
//   kAuto:      the CPU's fastest (x86-64: AVX-512 VNNI, else AVX2 with
//               AVX-VNNI's byte dot products where the CPU has them;
//               aarch64: NEON, with the dot-product instructions where the
//               CPU has them; Cortex-M4/M7: the DSP extension's dual 16-bit
//               MACs).
//   kNoAvx512:  as kAuto, but never the AVX-512 kernels: what an x86-64 CPU
//               with AVX2 and AVX-VNNI and without AVX-512 runs.
//   kAvx2:      nor AVX-VNNI: what an x86-64 CPU with AVX2 alone runs.
//   kPortable:  the portable kernels only (plain C++, no CPU extension).
// kNoAvx512 and kAvx2 are kAuto on other targets. rbd-bench takes the
// choice from RBD_KERNELS=auto|no-avx512|avx2|portable.
enum class KernelChoice : std::uint8_t { kAuto = 0, kPortable = 1, kNoAvx512 = 2, kAvx2 = 3 };
void set_kernel_choice(KernelChoice choice) noexcept;
KernelChoice kernel_choice() noexcept;

// Runs one network. The input tensor (CHW, the model's element type) must be
// in buffers[0]; buffers[b] must hold plan.buffer_elements[b] elements.
// *output points at the result (in one of the two buffers).
Status run_network(const Model& model, NetworkId network, void* const buffers[2], const void** output,
                   LayerObserver observer = nullptr, void* context = nullptr) noexcept;

}  // namespace rbd
