#include "memory.h"

#include <cstdlib>
#include <cstring>
#include <string>

#if defined(__GLIBC__)
#include <unistd.h>
#endif

namespace rbd::host {

void retain_freed_memory(char** argv) {
#if defined(__GLIBC__)
  static constexpr const char* kTunables = "glibc.malloc.mmap_max=0:glibc.malloc.trim_threshold=2147483647";
  const char* opt_out = std::getenv("RBD_DEFAULT_MALLOC");
  if (opt_out != nullptr && std::strcmp(opt_out, "0") != 0) return;
  const char* current = std::getenv("GLIBC_TUNABLES");
  if (current != nullptr && std::strstr(current, kTunables) != nullptr) return;  // already in effect
  std::string tunables = kTunables;
  if (current != nullptr && current[0] != '\0') tunables = std::string(current) + ":" + tunables;
  if (setenv("GLIBC_TUNABLES", tunables.c_str(), 1) != 0) return;
  execv("/proc/self/exe", argv);
  // Only reached when exec failed: carry on with the defaults, but do not
  // leave a GLIBC_TUNABLES behind that claims otherwise to child processes.
  if (current != nullptr) {
    setenv("GLIBC_TUNABLES", current, 1);
  } else {
    unsetenv("GLIBC_TUNABLES");
  }
#else
  (void)argv;
#endif
}

}  // namespace rbd::host
