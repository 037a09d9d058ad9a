// x86-64 AVX2 int8 kernels: not yet written; both functions decline and
// the portable kernels run.
#include "reference.h"

namespace rbd {
namespace kernels {

bool conv2d_i8_avx2(const Conv2dGeometry&, const std::int8_t*, std::int32_t, const std::int8_t*, const std::int32_t*,
                    const std::int32_t*, const std::uint8_t*, std::int32_t, std::int8_t*) noexcept {
  return false;
}
bool dense_i8_avx2(std::uint32_t, std::uint32_t, const std::int8_t*, std::int32_t, const std::int8_t*,
                   const std::int32_t*, const std::int32_t*, const std::uint8_t*, std::int32_t,
                   std::int8_t*) noexcept {
  return false;
}

}  // namespace kernels
}  // namespace rbd
