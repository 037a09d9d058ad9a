// Console and exit of the MPS2 boards through Arm semihosting: the debugger
// (or QEMU with -semihosting) services a BKPT 0xAB with the operation in r0
// and its argument in r1. No C library: newlib's printf would pull in malloc.
//
// Without a debugger attached, BKPT faults (and the fault handler's own
// semihosting call then locks the core up): a board that runs stand-alone
// supplies a UART console instead (docs/porting.md).
#include <cstdint>

#include "board/board.h"

namespace {

// Operation numbers and exit reasons of the Arm semihosting specification.
constexpr std::uint32_t kSysWrite0 = 0x04;                       // write a NUL-terminated string
constexpr std::uint32_t kSysExit = 0x18;                         // angel_SWIreason_ReportException
constexpr std::uint32_t kAdpStoppedApplicationExit = 0x20026;    // normal exit: host status 0
constexpr std::uint32_t kAdpStoppedRunTimeErrorUnknown = 0x20023;  // error exit: host status 1

std::uint32_t semihosting_call(std::uint32_t operation, std::uintptr_t argument) noexcept {
  std::uint32_t result = 0;
  __asm__ volatile(
      "mov r0, %[op]\n\t"
      "mov r1, %[arg]\n\t"
      "bkpt 0xab\n\t"
      "mov %[res], r0"
      : [res] "=r"(result)
      : [op] "r"(operation), [arg] "r"(argument)
      : "r0", "r1", "memory");
  return result;
}

}  // namespace

namespace rbd_board {

void init() noexcept {
  // QEMU's MPS2 runs from its fixed 25 MHz system clock and needs no set-up;
  // a real board configures its clock tree here.
}

void console_write(const char* text) noexcept {
  static_cast<void>(semihosting_call(kSysWrite0, reinterpret_cast<std::uintptr_t>(text)));
}

// The 32-bit form of SYS_EXIT carries a reason, not a status: "application
// exit" is success (status 0), any other reason failure (status 1).
[[noreturn]] void exit(int status) noexcept {
  const std::uint32_t reason = status == 0 ? kAdpStoppedApplicationExit : kAdpStoppedRunTimeErrorUnknown;
  static_cast<void>(semihosting_call(kSysExit, reason));
  for (;;) {
    __asm__ volatile("wfi");  // no debugger to stop us: park the core
  }
}

}  // namespace rbd_board
