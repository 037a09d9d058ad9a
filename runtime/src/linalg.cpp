#include "rbd/linalg.h"

#include "rbd/detmath.h"

namespace rbd {

float norm(const Vec3& a) noexcept { return detmath::sqrt(dot(a, a)); }

Mat3 identity() noexcept { return {{{1.0f, 0.0f, 0.0f}, {0.0f, 1.0f, 0.0f}, {0.0f, 0.0f, 1.0f}}}; }

bool all_finite(const Mat3& a) noexcept {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      if (!detmath::is_finite(a.m[r][c])) {
        return false;
      }
    }
  }
  return true;
}

Mat3 transpose(const Mat3& a) noexcept {
  Mat3 t{};
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      t.m[r][c] = a.m[c][r];
    }
  }
  return t;
}

Mat3 matmul(const Mat3& a, const Mat3& b) noexcept {
  Mat3 p{};
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      p.m[r][c] = (a.m[r][0] * b.m[0][c] + a.m[r][1] * b.m[1][c]) + a.m[r][2] * b.m[2][c];
    }
  }
  return p;
}

Vec3 matvec(const Mat3& a, const Vec3& v) noexcept {
  return {(a.m[0][0] * v.x + a.m[0][1] * v.y) + a.m[0][2] * v.z,
          (a.m[1][0] * v.x + a.m[1][1] * v.y) + a.m[1][2] * v.z,
          (a.m[2][0] * v.x + a.m[2][1] * v.y) + a.m[2][2] * v.z};
}

float trace(const Mat3& a) noexcept { return (a.m[0][0] + a.m[1][1]) + a.m[2][2]; }

Mat3 hat(const Vec3& a) noexcept { return {{{0.0f, -a.z, a.y}, {a.z, 0.0f, -a.x}, {-a.y, a.x, 0.0f}}}; }

Vec3 vee(const Mat3& a) noexcept {
  return {0.5f * (a.m[2][1] - a.m[1][2]), 0.5f * (a.m[0][2] - a.m[2][0]), 0.5f * (a.m[1][0] - a.m[0][1])};
}

Quat quat_mul(const Quat& p, const Quat& q) noexcept {
  return {((p.w * q.w - p.x * q.x) - p.y * q.y) - p.z * q.z,
          ((p.w * q.x + p.x * q.w) + p.y * q.z) - p.z * q.y,
          ((p.w * q.y - p.x * q.z) + p.y * q.w) + p.z * q.x,
          ((p.w * q.z + p.x * q.y) - p.y * q.x) + p.z * q.w};
}

Quat quat_conj(const Quat& q) noexcept { return {q.w, -q.x, -q.y, -q.z}; }

float quat_norm(const Quat& q) noexcept {
  return detmath::sqrt(((q.w * q.w + q.x * q.x) + q.y * q.y) + q.z * q.z);
}

}  // namespace rbd
