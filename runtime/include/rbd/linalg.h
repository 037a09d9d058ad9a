// Small fixed-size vectors, matrices and quaternions in float32.
//
// Conventions (docs/numerics.md):
//   - Mat3 is row-major: m[row][col].
//   - Quat is Hamilton, scalar first [w, x, y, z].
//   - hat(a) b = a x b; vee(hat(a)) = a.
// Every function here is total (no fallible call), so none returns a Status;
// the fallible ones (normalisation) are in so3.h. The evaluation order of each
// sum is fixed by the code: with -ffp-contract=off the bits do not depend on
// the compiler.
#pragma once

// Code that includes this header computes with its inline functions, so it
// must keep IEEE-754 semantics too. rbd::runtime carries -ffp-contract=off as
// a usage requirement (docs/porting.md); fast-math cannot be undone per
// function, so it is refused here.
#if defined(__FAST_MATH__)
#error "rbd: the runtime's float results are bit-exact only without -ffast-math (docs/porting.md)"
#endif

namespace rbd {

struct Vec3 {
  float x;
  float y;
  float z;
};

struct Mat3 {
  float m[3][3];
};

struct Quat {
  float w;
  float x;
  float y;
  float z;
};

inline Vec3 add(const Vec3& a, const Vec3& b) noexcept { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 sub(const Vec3& a, const Vec3& b) noexcept { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 scale(const Vec3& a, float s) noexcept { return {a.x * s, a.y * s, a.z * s}; }
inline float dot(const Vec3& a, const Vec3& b) noexcept { return (a.x * b.x + a.y * b.y) + a.z * b.z; }
inline Vec3 cross(const Vec3& a, const Vec3& b) noexcept {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

float norm(const Vec3& a) noexcept;

Mat3 identity() noexcept;
Mat3 transpose(const Mat3& a) noexcept;
Mat3 matmul(const Mat3& a, const Mat3& b) noexcept;
Vec3 matvec(const Mat3& a, const Vec3& v) noexcept;
float trace(const Mat3& a) noexcept;
// True where all nine entries are finite.
bool all_finite(const Mat3& a) noexcept;

// hat(a) = [a]x, the skew-symmetric matrix with hat(a) b = a x b.
Mat3 hat(const Vec3& a) noexcept;
// vee of the skew part: vee(A) = (A21 - A12, A02 - A20, A10 - A01) / 2,
// so that vee(hat(a)) = a exactly.
Vec3 vee(const Mat3& a) noexcept;

// Hamilton product p (x) q.
Quat quat_mul(const Quat& p, const Quat& q) noexcept;
// Conjugate [w, -x, -y, -z] (the inverse of a unit quaternion).
Quat quat_conj(const Quat& q) noexcept;
float quat_norm(const Quat& q) noexcept;

}  // namespace rbd
