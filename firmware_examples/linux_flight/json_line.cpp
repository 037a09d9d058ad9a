#include "json_line.h"

#include <cstdarg>
#include <cstdio>

namespace rbd_flight {

void line_clear(JsonLine* line) noexcept {
  line->used = 0;
  line->overflowed = false;
  if (line->capacity > 0) {
    line->text[0] = '\0';
  }
}

void line_append(JsonLine* line, const char* format, ...) noexcept {
  if (line->overflowed) {
    return;
  }
  std::va_list args;
  va_start(args, format);
  const int n = std::vsnprintf(line->text + line->used, line->capacity - line->used, format, args);
  va_end(args);
  if (n < 0 || static_cast<std::size_t>(n) >= line->capacity - line->used) {
    line->overflowed = true;
    return;
  }
  line->used += static_cast<std::size_t>(n);
}

void line_append_quat(JsonLine* line, const rbd::Quat& q) noexcept {
  line_append(line, "[%.9g, %.9g, %.9g, %.9g]", static_cast<double>(q.w), static_cast<double>(q.x),
              static_cast<double>(q.y), static_cast<double>(q.z));
}

void line_append_vec3(JsonLine* line, const rbd::Vec3& v) noexcept {
  line_append(line, "[%.9g, %.9g, %.9g]", static_cast<double>(v.x), static_cast<double>(v.y),
              static_cast<double>(v.z));
}

void line_append_float(JsonLine* line, float v) noexcept { line_append(line, "%.9g", static_cast<double>(v)); }

}  // namespace rbd_flight
