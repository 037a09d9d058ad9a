// One JSON output line of the flight loop, built in a static buffer with
// snprintf (no stream, no allocation).
#pragma once

#include <cstddef>

#include "rbd/linalg.h"

namespace rbd_flight {

struct JsonLine {
  char* text;
  std::size_t capacity;
  std::size_t used;
  bool overflowed;  // some text did not fit: the line is not to be used
};

void line_clear(JsonLine* line) noexcept;

// Appends printf-formatted text.
void line_append(JsonLine* line, const char* format, ...) noexcept __attribute__((format(printf, 2, 3)));

// [w, x, y, z], [x, y, z] and one number, each number as %.9g (a float's
// exact round trip).
void line_append_quat(JsonLine* line, const rbd::Quat& q) noexcept;
void line_append_vec3(JsonLine* line, const rbd::Vec3& v) noexcept;
void line_append_float(JsonLine* line, float v) noexcept;

}  // namespace rbd_flight
