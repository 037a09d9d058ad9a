// Startup code of the MPS2 boards (AN385 Cortex-M3, AN386 Cortex-M4F): the
// vector table and the reset handler. No C library start-up code is linked
// (-nostartfiles); this file is all that runs before rbd_firmware_main.
#include <cstdint>

#include "board/board.h"

// Symbols of the linker script (board/mps2/mps2.ld).
extern "C" {
extern std::uint32_t __data_load_start[];
extern std::uint32_t __data_start[];
extern std::uint32_t __data_end[];
extern std::uint32_t __bss_start[];
extern std::uint32_t __bss_end[];
extern std::uint32_t __stack_bottom[];
extern std::uint32_t __stack_top[];

[[noreturn]] void rbd_reset_handler() noexcept;
[[noreturn]] void rbd_fault_handler() noexcept;
}

namespace rbd_board {
// The stack is painted with this word at reset, so stack_bytes_used() can
// find how deep it ever went.
constexpr std::uint32_t kStackPaint = 0x5a5aa5a5u;
}  // namespace rbd_board

namespace {

using Handler = void (*)() noexcept;

// Interrupt lines of the AN385/AN386 images (QEMU models 32).
constexpr int kExternalInterrupts = 32;
constexpr int kSystemExceptions = 15;  // reset .. SysTick, after the initial SP

}  // namespace

// The vector table after its first word (the initial SP, placed by the
// linker script): reset, then every exception and interrupt. Nothing here
// enables an interrupt, so any exception is a fault: it reports and exits.
extern "C" __attribute__((section(".vectors"), used))
const Handler rbd_vector_table[kSystemExceptions + kExternalInterrupts] = {
    rbd_reset_handler,  // Reset
    rbd_fault_handler,  // NMI
    rbd_fault_handler,  // HardFault
    rbd_fault_handler,  // MemManage
    rbd_fault_handler,  // BusFault
    rbd_fault_handler,  // UsageFault
    nullptr, nullptr, nullptr, nullptr,  // reserved
    rbd_fault_handler,  // SVCall
    rbd_fault_handler,  // DebugMonitor
    nullptr,            // reserved
    rbd_fault_handler,  // PendSV
    rbd_fault_handler,  // SysTick
    rbd_fault_handler, rbd_fault_handler, rbd_fault_handler, rbd_fault_handler, rbd_fault_handler,
    rbd_fault_handler, rbd_fault_handler, rbd_fault_handler, rbd_fault_handler, rbd_fault_handler,
    rbd_fault_handler, rbd_fault_handler, rbd_fault_handler, rbd_fault_handler, rbd_fault_handler,
    rbd_fault_handler, rbd_fault_handler, rbd_fault_handler, rbd_fault_handler, rbd_fault_handler,
    rbd_fault_handler, rbd_fault_handler, rbd_fault_handler, rbd_fault_handler, rbd_fault_handler,
    rbd_fault_handler, rbd_fault_handler, rbd_fault_handler, rbd_fault_handler, rbd_fault_handler,
    rbd_fault_handler, rbd_fault_handler,
};

// Built with -fno-tree-loop-distribute-patterns (CMakeLists.txt), so the
// copy and fill loops stay loops and call no memcpy/memset before the C
// library's data would be set up.
extern "C" [[noreturn]] void rbd_reset_handler() noexcept {
#if defined(__ARM_FP)
  // Full access to coprocessors 10 and 11 (the FPU) in CPACR, before the
  // first floating-point instruction; the barriers make it take effect.
  volatile std::uint32_t* const cpacr = reinterpret_cast<volatile std::uint32_t*>(0xE000ED88u);
  *cpacr = *cpacr | (0xFu << 20);
  __asm__ volatile("dsb\n\tisb" ::: "memory");
#endif
  const std::uint32_t* src = __data_load_start;
  for (std::uint32_t* dst = __data_start; dst < __data_end; ++dst, ++src) {
    *dst = *src;
  }
  for (std::uint32_t* dst = __bss_start; dst < __bss_end; ++dst) {
    *dst = 0u;
  }
  // Paint the stack below the reset handler's own frame (64 bytes of margin).
  std::uint32_t* sp = nullptr;
  __asm__ volatile("mov %0, sp" : "=r"(sp));
  for (std::uint32_t* p = __stack_bottom; p < sp - 16; ++p) {
    *p = rbd_board::kStackPaint;
  }
  rbd_board::init();
  rbd_board::exit(rbd_firmware_main());
}

extern "C" [[noreturn]] void rbd_fault_handler() noexcept {
  rbd_board::console_write("rbd firmware: unexpected exception or fault\n");
  rbd_board::exit(1);
}

namespace rbd_board {

std::uint32_t stack_bytes_total() noexcept {
  return static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(__stack_top) -
                                    reinterpret_cast<std::uintptr_t>(__stack_bottom));
}

std::uint32_t stack_bytes_used() noexcept {
  const std::uint32_t* p = __stack_bottom;
  while (p < __stack_top && *p == kStackPaint) {
    ++p;
  }
  return static_cast<std::uint32_t>(reinterpret_cast<std::uintptr_t>(__stack_top) -
                                    reinterpret_cast<std::uintptr_t>(p));
}

}  // namespace rbd_board
