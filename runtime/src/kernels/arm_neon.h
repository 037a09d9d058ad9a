// Entry points of the aarch64 Advanced SIMD kernels' two int8 paths, for
// tests and instruction counts (arm_neon.cpp). The network calls only the
// conv2d_i8_neon / dense_i8_neon dispatchers of reference.h.
#pragma once

#include <cstdint>

#include "reference.h"

namespace rbd {
namespace kernels {
namespace neon {

enum class Int8Path : std::uint8_t {
  kWidening = 0,    // smlal on int16 differences: any ARMv8-A CPU
  kDotProduct = 1,  // sdot: CPUs with the dot-product extension (FEAT_DotProd)
};

// True on aarch64 when the CPU has the dot-product instructions (getauxval
// on Linux, the compiler's target elsewhere; checked once) and the kernel
// choice (rbd/network.h) is not kPortable. False on every other target.
bool dotprod_available() noexcept;

// conv2d_i8_neon / dense_i8_neon restricted to one path: false without
// writing when the path is unavailable (another target, no dot-product
// instructions, kPortable) or the layer is outside it.
bool conv2d_i8_path(Int8Path path, const Conv2dGeometry& g, const std::int8_t* in, std::int32_t zp_in,
                    const std::int8_t* w, const std::int32_t* b, const std::int32_t* multiplier,
                    const std::uint8_t* shift, std::int32_t zp_out, std::int8_t* out) noexcept;
bool dense_i8_path(Int8Path path, std::uint32_t n_in, std::uint32_t n_out, const std::int8_t* in, std::int32_t zp_in,
                   const std::int8_t* w, const std::int32_t* b, const std::int32_t* multiplier,
                   const std::uint8_t* shift, std::int32_t zp_out, std::int8_t* out) noexcept;

}  // namespace neon
}  // namespace kernels
}  // namespace rbd
