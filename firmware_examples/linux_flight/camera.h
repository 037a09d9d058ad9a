// The camera interface of the Linux flight example: one call that delivers
// the next frame into caller memory. Here a directory of raw frames
// (frame_00000.rgb, frame_00001.rgb, ...: H x W x 3 bytes each) implements
// it; a flight board implements the same two functions over its driver.
#pragma once

#include <cstddef>
#include <cstdint>

namespace rbd_flight {

struct Camera {
  const char* directory;
  std::uint32_t next_index;
};

// Opens the camera (here: remembers the directory). False if unusable.
bool camera_open(Camera* camera, const char* directory) noexcept;

// Copies the next frame into `frame` (exactly `bytes` bytes). False when
// there is no further frame or it has another size.
bool camera_next_frame(Camera* camera, std::uint8_t* frame, std::size_t bytes) noexcept;

}  // namespace rbd_flight
