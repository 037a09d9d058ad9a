// The process's resident memory, from /proc/self/status (read with POSIX
// open/read into a static buffer).
#pragma once

#include <cstdint>

namespace rbd_flight {

struct ResidentMemory {
  std::int64_t rss_kib;  // VmRSS: resident now; -1 if unknown
  std::int64_t hwm_kib;  // VmHWM: the most resident so far; -1 if unknown
  std::int64_t anon_kib; // RssAnon: the resident part that is not a file (heap, static data, stack); -1 if unknown
};

ResidentMemory read_resident_memory() noexcept;

}  // namespace rbd_flight
