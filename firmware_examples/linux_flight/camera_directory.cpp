#include <fcntl.h>
#include <unistd.h>

#include <cstdio>

#include "camera.h"

namespace rbd_flight {

bool camera_open(Camera* camera, const char* directory) noexcept {
  if (camera == nullptr || directory == nullptr) {
    return false;
  }
  camera->directory = directory;
  camera->next_index = 0;
  return true;
}

bool camera_next_frame(Camera* camera, std::uint8_t* frame, std::size_t bytes) noexcept {
  char path[4096];
  const int n = std::snprintf(path, sizeof path, "%s/frame_%05u.rgb", camera->directory, camera->next_index);
  if (n <= 0 || static_cast<std::size_t>(n) >= sizeof path) {
    return false;
  }
  // POSIX read into the caller's buffer: no stdio stream, no allocation.
  const int fd = ::open(path, O_RDONLY);
  if (fd < 0) {
    return false;
  }
  std::size_t got = 0;
  while (got < bytes) {
    const ssize_t chunk = ::read(fd, frame + got, bytes - got);
    if (chunk <= 0) {
      break;
    }
    got += static_cast<std::size_t>(chunk);
  }
  std::uint8_t extra = 0;
  const bool exact = got == bytes && ::read(fd, &extra, 1) == 0;
  ::close(fd);
  if (!exact) {
    return false;
  }
  ++camera->next_index;
  return true;
}

}  // namespace rbd_flight
