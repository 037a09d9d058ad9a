// Cortex-M DSP-extension kernels: not yet written; every function declines
// and the portable kernels run.
#include "reference.h"

namespace rbd {
namespace kernels {

bool conv2d_i8_dsp(const Conv2dGeometry&, const std::int8_t*, std::int32_t, const std::int8_t*, const std::int32_t*,
                   const std::int32_t*, const std::uint8_t*, std::int32_t, std::int8_t*) noexcept {
  return false;
}
bool dense_i8_dsp(std::uint32_t, std::uint32_t, const std::int8_t*, std::int32_t, const std::int8_t*,
                  const std::int32_t*, const std::int32_t*, const std::uint8_t*, std::int32_t,
                  std::int8_t*) noexcept {
  return false;
}

}  // namespace kernels
}  // namespace rbd
