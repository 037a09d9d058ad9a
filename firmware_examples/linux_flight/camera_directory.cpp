// The camera interface over a directory of raw frames (camera.h). POSIX
// open/read into the caller's buffer: no stdio stream, no allocation.
#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>

#include "camera.h"

namespace rbd_flight {

namespace {

constexpr std::size_t kPathBytes = 4096;
constexpr std::int64_t kMaxDelayUs = 1000000000000;  // 11.6 days: larger is a broken file

// FRAME_DIR/frame_NNNNN<suffix>; false if the path does not fit.
bool frame_path(const Camera& camera, std::uint32_t index, const char* suffix, char (&path)[kPathBytes]) noexcept {
  const int n = std::snprintf(path, sizeof path, "%s/frame_%05u%s", camera.config.directory, index, suffix);
  return n > 0 && static_cast<std::size_t>(n) < sizeof path;
}

// True unless the file of frame `index` does not exist ("no such file").
bool frame_exists(const Camera& camera, std::uint32_t index) noexcept {
  char path[kPathBytes];
  if (!frame_path(camera, index, ".rgb", path)) {
    return true;  // an unusable path is a read error, not a missing frame
  }
  return ::access(path, F_OK) == 0 || errno != ENOENT;
}

// Frame `index` is missing: the recording ends there if the end_gap - 1
// frames after it are missing too.
bool recording_ends_at(const Camera& camera, std::uint32_t index) noexcept {
  for (std::uint32_t k = 1; k < camera.config.end_gap; ++k) {
    if (frame_exists(camera, index + k)) {
      return false;
    }
  }
  return true;
}

// read() until `bytes` are in or the file ends; -1 on a read error.
std::int64_t read_fully(int fd, std::uint8_t* buffer, std::size_t bytes) noexcept {
  std::size_t got = 0;
  while (got < bytes) {
    const ssize_t chunk = ::read(fd, buffer + got, bytes - got);
    if (chunk < 0 && errno == EINTR) {
      continue;
    }
    if (chunk < 0) {
      return -1;
    }
    if (chunk == 0) {
      break;
    }
    got += static_cast<std::size_t>(chunk);
  }
  return static_cast<std::int64_t>(got);
}

// The delivery delay of frame `index` in ns: 0 without a .delay_us file;
// false if the file is there but is not one decimal number (whitespace around it allowed).
bool read_delay_ns(const Camera& camera, std::uint32_t index, std::int64_t* delay_ns) noexcept {
  *delay_ns = 0;
  char path[kPathBytes];
  if (!frame_path(camera, index, ".delay_us", path)) {
    return false;
  }
  const int fd = ::open(path, O_RDONLY);
  if (fd < 0) {
    return errno == ENOENT;
  }
  std::uint8_t text[32];
  const std::int64_t got = read_fully(fd, text, sizeof text);
  ::close(fd);
  if (got <= 0 || got == static_cast<std::int64_t>(sizeof text)) {
    return false;
  }
  std::int64_t i = 0;
  while (i < got && (text[i] == ' ' || text[i] == '\t')) {
    ++i;
  }
  std::int64_t us = 0;
  int digits = 0;
  for (; i < got && text[i] >= '0' && text[i] <= '9'; ++i, ++digits) {
    us = us * 10 + (text[i] - '0');
    if (us > kMaxDelayUs) {
      return false;
    }
  }
  for (; i < got; ++i) {
    if (text[i] != ' ' && text[i] != '\t' && text[i] != '\n' && text[i] != '\r') {
      return false;
    }
  }
  *delay_ns = us * 1000;
  return digits > 0;
}

// Reads the open frame file: kOk for exactly `bytes` bytes.
FrameStatus read_frame(int fd, std::uint8_t* frame, std::size_t bytes) noexcept {
  const std::int64_t got = read_fully(fd, frame, bytes);
  if (got < 0) {
    return FrameStatus::kUnreadable;
  }
  if (got != static_cast<std::int64_t>(bytes)) {
    return FrameStatus::kWrongSize;
  }
  std::uint8_t extra = 0;
  const std::int64_t more = read_fully(fd, &extra, 1);
  if (more < 0) {
    return FrameStatus::kUnreadable;
  }
  return more == 0 ? FrameStatus::kOk : FrameStatus::kWrongSize;
}

// Opens frame `index`: the descriptor, or -1 with *status kMissing or kUnreadable.
int open_frame(const Camera& camera, std::uint32_t index, FrameStatus* status) noexcept {
  char path[kPathBytes];
  if (!frame_path(camera, index, ".rgb", path)) {
    *status = FrameStatus::kUnreadable;
    return -1;
  }
  const int fd = ::open(path, O_RDONLY);
  if (fd < 0) {
    *status = errno == ENOENT ? FrameStatus::kMissing : FrameStatus::kUnreadable;
  }
  return fd;
}

// Waits the frame's delay (at most until the deadline), then reads it.
FrameStatus deliver(const Camera& camera, std::uint32_t index, int fd, FlightClock* clock, std::int64_t deadline_ns,
                    std::uint8_t* frame, std::size_t bytes) noexcept {
  std::int64_t delay_ns = 0;
  if (!read_delay_ns(camera, index, &delay_ns)) {
    return FrameStatus::kUnreadable;
  }
  const std::int64_t arrival_ns = clock_now_ns(*clock) + delay_ns;
  if (arrival_ns > deadline_ns) {
    clock_wait_until(clock, deadline_ns);  // the camera gives up at the deadline
    return FrameStatus::kLate;
  }
  clock_wait_until(clock, arrival_ns);
  const FrameStatus status = read_frame(fd, frame, bytes);
  if (status == FrameStatus::kOk && clock_now_ns(*clock) > deadline_ns) {
    return FrameStatus::kLate;  // the read itself ended after the deadline (real clock)
  }
  return status;
}

}  // namespace

const char* frame_status_name(FrameStatus status) noexcept {
  switch (status) {
    case FrameStatus::kOk:
      return "ok";
    case FrameStatus::kMissing:
      return "missing";
    case FrameStatus::kWrongSize:
      return "wrong_size";
    case FrameStatus::kUnreadable:
      return "unreadable";
    case FrameStatus::kLate:
      return "late";
    case FrameStatus::kEnd:
      return "end";
  }
  return "unknown";
}

bool camera_open(Camera* camera, const CameraConfig& config) noexcept {
  if (camera == nullptr || config.directory == nullptr || config.end_gap < 1) {
    return false;
  }
  const int fd = ::open(config.directory, O_RDONLY | O_DIRECTORY);
  if (fd < 0) {
    return false;
  }
  ::close(fd);
  camera->config = config;
  camera->next_index = 0;
  return true;
}

FrameStatus camera_next_frame(Camera* camera, FlightClock* clock, std::int64_t deadline_ns, std::uint8_t* frame,
                              std::size_t bytes) noexcept {
  std::uint32_t index = camera->next_index;
  FrameStatus status = FrameStatus::kOk;
  int fd = open_frame(*camera, index, &status);
  if (fd < 0 && status == FrameStatus::kMissing && recording_ends_at(*camera, index)) {
    if (!camera->config.loop_recording || index == 0) {
      return FrameStatus::kEnd;
    }
    index = 0;
    fd = open_frame(*camera, index, &status);
    if (fd < 0 && status == FrameStatus::kMissing && recording_ends_at(*camera, index)) {
      camera->next_index = 0;
      return FrameStatus::kEnd;  // nothing to loop over
    }
  }
  camera->next_index = index + 1;
  if (fd < 0) {
    return status;
  }
  status = deliver(*camera, index, fd, clock, deadline_ns, frame, bytes);
  ::close(fd);
  return status;
}

}  // namespace rbd_flight
