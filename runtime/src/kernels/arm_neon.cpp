// aarch64 Advanced SIMD kernels: not yet written; every function declines
// and the portable kernels run.
#include "reference.h"

namespace rbd {
namespace kernels {

bool conv2d_i8_neon(const Conv2dGeometry&, const std::int8_t*, std::int32_t, const std::int8_t*, const std::int32_t*,
                    const std::int32_t*, const std::uint8_t*, std::int32_t, std::int8_t*) noexcept {
  return false;
}
bool dense_i8_neon(std::uint32_t, std::uint32_t, const std::int8_t*, std::int32_t, const std::int8_t*,
                   const std::int32_t*, const std::int32_t*, const std::uint8_t*, std::int32_t,
                   std::int8_t*) noexcept {
  return false;
}
bool conv2d_f32_neon(const Conv2dGeometry&, const float*, const float*, const float*, float*) noexcept { return false; }
bool dense_f32_neon(std::uint32_t, std::uint32_t, const float*, const float*, const float*, float*) noexcept {
  return false;
}
bool elu_f32_neon(float, std::uint32_t, float*) noexcept { return false; }

}  // namespace kernels
}  // namespace rbd
