// Number formatting for the console, without a C library (no printf).
#pragma once

#include <cstdint>

namespace rbd_firmware {

// "0x" and 16 lower-case hex digits, NUL-terminated.
inline void format_hex64(std::uint64_t value, char (&out)[19]) noexcept {
  constexpr char kDigits[] = "0123456789abcdef";
  out[0] = '0';
  out[1] = 'x';
  for (int i = 0; i < 16; ++i) {
    out[2 + i] = kDigits[(value >> (60 - 4 * i)) & 0xfu];
  }
  out[18] = '\0';
}

// Decimal, NUL-terminated (at most 10 digits for 32 bits).
inline void format_u32(std::uint32_t value, char (&out)[11]) noexcept {
  char reversed[10];
  int n = 0;
  do {
    reversed[n++] = static_cast<char>('0' + value % 10u);
    value /= 10u;
  } while (value != 0u && n < 10);
  for (int i = 0; i < n; ++i) {
    out[i] = reversed[n - 1 - i];
  }
  out[n] = '\0';
}

}  // namespace rbd_firmware
