#include "process_memory.h"

#include <fcntl.h>
#include <unistd.h>

#include <cstring>

namespace rbd_flight {

namespace {

char g_status[8192];

// The number after "key" (in kB) in the text, or -1.
std::int64_t field_kib(const char* text, const char* key) noexcept {
  const char* at = std::strstr(text, key);
  if (at == nullptr) {
    return -1;
  }
  at += std::strlen(key);
  while (*at == ' ' || *at == '\t') {
    ++at;
  }
  std::int64_t kib = 0;
  int digits = 0;
  for (; *at >= '0' && *at <= '9'; ++at, ++digits) {
    kib = kib * 10 + (*at - '0');
  }
  return digits > 0 ? kib : -1;
}

}  // namespace

ResidentMemory read_resident_memory() noexcept {
  ResidentMemory memory{-1, -1, -1};
  const int fd = ::open("/proc/self/status", O_RDONLY);
  if (fd < 0) {
    return memory;
  }
  std::size_t used = 0;
  for (;;) {
    const ssize_t n = ::read(fd, g_status + used, sizeof g_status - 1 - used);
    if (n <= 0) {
      break;
    }
    used += static_cast<std::size_t>(n);
  }
  ::close(fd);
  g_status[used] = '\0';
  memory.rss_kib = field_kib(g_status, "\nVmRSS:");
  memory.hwm_kib = field_kib(g_status, "\nVmHWM:");
  memory.anon_kib = field_kib(g_status, "\nRssAnon:");
  return memory;
}

}  // namespace rbd_flight
