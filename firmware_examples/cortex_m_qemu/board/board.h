// The porting layer of the bare-metal example: the only functions a new
// board supplies (docs/porting.md). The application (app/) calls nothing
// else of the hardware.
//
// A board also supplies its startup code (vector table, reset handler that
// copies .data, zeroes .bss, enables the FPU where there is one and calls
// rbd_firmware_main) and its linker script (memory map, static stack).
#pragma once

#include <cstdint>

namespace rbd_board {

// Once, from the reset handler, after .data/.bss are set up and before the
// application: clocks and anything the console needs.
void init() noexcept;

// Writes a NUL-terminated string to the board's console (blocking, no
// buffering, no heap).
void console_write(const char* text) noexcept;

// Ends the program with status 0 (success) or non-zero (failure) and never
// returns. On a debugger or simulator this is the host's exit status; on a
// board without one, it parks the CPU.
[[noreturn]] void exit(int status) noexcept;

// Bytes of the static stack that were ever used since reset (the reset
// handler paints the stack; this finds the deepest overwritten word), and
// the stack's size.
std::uint32_t stack_bytes_used() noexcept;
std::uint32_t stack_bytes_total() noexcept;

}  // namespace rbd_board

// The application's entry point, called by the reset handler; its return
// value is passed to rbd_board::exit.
int rbd_firmware_main() noexcept;
