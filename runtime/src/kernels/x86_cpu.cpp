// x86-64 CPU features for the kernels that use them (x86_avx512.cpp,
// x86_avx2.cpp, x86_f32.cpp), found once with CPUID and XGETBV.
#include "reference.h"

#include "x86_intrinsics.h"

#if RBD_X86_INTRINSICS
#include <cpuid.h>

#include <atomic>
#endif

namespace rbd {
namespace kernels {

#if RBD_X86_INTRINSICS
namespace {

constexpr bool bit(unsigned value, unsigned index) noexcept { return ((value >> index) & 1u) != 0u; }

// XCR0: which register state the operating system saves on a context switch.
__attribute__((target("xsave"))) unsigned long long saved_state() noexcept {
  return static_cast<unsigned long long>(_xgetbv(0));
}

unsigned detect() noexcept {
  unsigned a = 0;
  unsigned b = 0;
  unsigned c = 0;
  unsigned d = 0;
  if (__get_cpuid(1, &a, &b, &c, &d) == 0 || !bit(c, 27)) {  // OSXSAVE: xgetbv usable
    return 0u;
  }
  const unsigned long long xcr0 = saved_state();
  const bool os_avx = (xcr0 & 0x6u) == 0x6u;         // SSE and AVX state
  const bool os_avx512 = (xcr0 & 0xE6u) == 0xE6u;    // and opmask, both halves of the ZMM state
  if (!os_avx || __get_cpuid_count(7, 0, &a, &b, &c, &d) == 0) {
    return 0u;
  }
  unsigned features = 0u;
  // EBX: AVX2 5, AVX512F 16, DQ 17, BW 30, VL 31; ECX: VBMI 1, VNNI 11.
  if (bit(b, 5)) {
    features |= kX86Avx2;
    // Leaf 7 sub-leaf 1 (EAX of sub-leaf 0: the last sub-leaf), EAX bit 4: AVX-VNNI.
    unsigned a1 = 0;
    unsigned b1 = 0;
    unsigned c1 = 0;
    unsigned d1 = 0;
    if (a >= 1u && __get_cpuid_count(7, 1, &a1, &b1, &c1, &d1) != 0 && bit(a1, 4)) {
      features |= kX86AvxVnni;
    }
  }
  if (os_avx512 && bit(b, 5) && bit(b, 16)) {
    features |= kX86Avx512F;
    if (bit(b, 17) && bit(b, 30) && bit(b, 31) && bit(c, 1) && bit(c, 11)) {
      features |= kX86Avx512Int8;
    }
  }
  return features;
}

}  // namespace

unsigned x86_cpu_features() noexcept {
  // Bit 31: known. Constant-initialised (no guard); relaxed, since every
  // thread that detects finds the same answer.
  static std::atomic<unsigned> state{0u};
  unsigned known = state.load(std::memory_order_relaxed);
  if (known == 0u) {
    known = detect() | 0x80000000u;
    state.store(known, std::memory_order_relaxed);
  }
  return known & ~0x80000000u;
}
#else
unsigned x86_cpu_features() noexcept { return 0u; }
#endif

}  // namespace kernels
}  // namespace rbd
