// The camera interface of the Linux flight example: one call that delivers
// the next frame into caller memory, or says why it does not. Here a
// directory of raw frames (camera_directory.cpp) implements it; a flight
// board implements the same functions over its driver.
//
// The directory camera: frame i is FRAME_DIR/frame_NNNNN.rgb (NNNNN = i,
// five digits or more), H x W x 3 bytes. An optional frame_NNNNN.delay_us
// holds a decimal number of microseconds the camera takes to deliver frame i
// (simulated exposure and readout latency). The recording ends at the first
// run of `end_gap` consecutive missing frames; a shorter run of missing
// frames is a gap in the recording (kMissing for each).
#pragma once

#include <cstddef>
#include <cstdint>

#include "flight_clock.h"

namespace rbd_flight {

enum class FrameStatus : std::uint8_t {
  kOk = 0,
  kMissing,     // no file for this frame (a gap in the recording)
  kWrongSize,   // the file is not H x W x 3 bytes (truncated or too long)
  kUnreadable,  // open or read failed (not "no such file": e.g. a directory), or a bad .delay_us
  kLate,        // not delivered by the tick's deadline; the frame is dropped
  kEnd,         // no further frame: the recording is over
};

constexpr int kFrameStatusCount = 6;

// "ok", "missing", "wrong_size", "unreadable", "late", "end". Never null.
const char* frame_status_name(FrameStatus status) noexcept;

struct CameraConfig {
  const char* directory;
  std::uint32_t end_gap;  // the recording ends at this many consecutive missing frames (>= 1)
  bool loop_recording;    // at the end of the recording, continue with frame 0
};

struct Camera {
  CameraConfig config;
  std::uint32_t next_index;  // the frame the next call delivers
};

// Opens the camera (here: checks that the directory can be opened). False if
// unusable.
bool camera_open(Camera* camera, const CameraConfig& config) noexcept;

// Delivers the next frame into `frame` (exactly `bytes` bytes) by
// `deadline_ns` on `clock`, and moves on to the frame after it. The wait for
// a slow frame goes through `clock`; the camera waits at most until the
// deadline, and a frame not delivered by then is kLate. Any status but kOk
// leaves `frame` undefined. kEnd does not move on: every later call gives
// kEnd too.
FrameStatus camera_next_frame(Camera* camera, FlightClock* clock, std::int64_t deadline_ns, std::uint8_t* frame,
                              std::size_t bytes) noexcept;

}  // namespace rbd_flight
