#include "rbd/so3.h"

#include "rbd/detmath.h"

namespace rbd {
namespace {

constexpr float kMinNormSquared = 1e-24f;     // |x| < 1e-12 counts as zero
constexpr float kMinSinUV = 1e-5f;            // u, v closer than 1e-5 rad are parallel

bool finite3(const Vec3& v) noexcept {
  return detmath::is_finite(v.x) && detmath::is_finite(v.y) && detmath::is_finite(v.z);
}

}  // namespace

Status quat_normalize(const Quat& q, Quat* unit_q) noexcept {
  if (unit_q == nullptr) {
    return Status::kInvalidArgument;
  }
  if (!detmath::is_finite(q.w) || !detmath::is_finite(q.x) || !detmath::is_finite(q.y) ||
      !detmath::is_finite(q.z)) {
    return Status::kNotFinite;
  }
  Quat s = q;
  float n2 = ((s.w * s.w + s.x * s.x) + s.y * s.y) + s.z * s.z;
  if (!detmath::is_finite(n2)) {
    // |q|^2 overflows for a finite q with a component above ~1e19; 1/|q|
    // would then be 0 and the "unit" quaternion zero. Scale by 2^-100 first
    // (exact: a power of two; the largest component stays above 2^-40).
    const float k = 0x1p-100f;
    s = {s.w * k, s.x * k, s.y * k, s.z * k};
    n2 = ((s.w * s.w + s.x * s.x) + s.y * s.y) + s.z * s.z;
  }
  if (!(n2 >= kMinNormSquared)) {
    return Status::kZeroNorm;
  }
  const float inv = 1.0f / detmath::sqrt(n2);
  *unit_q = {s.w * inv, s.x * inv, s.y * inv, s.z * inv};
  return Status::kOk;
}

Mat3 quat_to_matrix(const Quat& q) noexcept {
  const float xx = q.x * q.x;
  const float yy = q.y * q.y;
  const float zz = q.z * q.z;
  const float xy = q.x * q.y;
  const float xz = q.x * q.z;
  const float yz = q.y * q.z;
  const float wx = q.w * q.x;
  const float wy = q.w * q.y;
  const float wz = q.w * q.z;
  return {{{1.0f - 2.0f * (yy + zz), 2.0f * (xy - wz), 2.0f * (xz + wy)},
           {2.0f * (xy + wz), 1.0f - 2.0f * (xx + zz), 2.0f * (yz - wx)},
           {2.0f * (xz - wy), 2.0f * (yz + wx), 1.0f - 2.0f * (xx + yy)}}};
}

Status shepperd_quaternion(const Mat3& R, Quat* q) noexcept {
  if (q == nullptr) {
    return Status::kInvalidArgument;
  }
  if (!all_finite(R)) {
    return Status::kNotFinite;
  }
  const float tr = trace(R);
  // 4w^2 = 1 + tr, 4x^2 = 1 + 2 R00 - tr, 4y^2 = 1 + 2 R11 - tr, 4z^2 = 1 + 2 R22 - tr.
  const float cand_w = tr;
  const float cand_x = R.m[0][0];
  const float cand_y = R.m[1][1];
  const float cand_z = R.m[2][2];
  Quat out{};
  if (cand_w >= cand_x && cand_w >= cand_y && cand_w >= cand_z) {
    const float w4 = 2.0f * detmath::sqrt(1.0f + tr);  // = 4w
    out = {0.25f * w4, (R.m[2][1] - R.m[1][2]) / w4, (R.m[0][2] - R.m[2][0]) / w4, (R.m[1][0] - R.m[0][1]) / w4};
  } else if (cand_x >= cand_y && cand_x >= cand_z) {
    const float x4 = 2.0f * detmath::sqrt(((1.0f + R.m[0][0]) - R.m[1][1]) - R.m[2][2]);  // = 4x
    out = {(R.m[2][1] - R.m[1][2]) / x4, 0.25f * x4, (R.m[0][1] + R.m[1][0]) / x4, (R.m[0][2] + R.m[2][0]) / x4};
  } else if (cand_y >= cand_z) {
    const float y4 = 2.0f * detmath::sqrt(((1.0f - R.m[0][0]) + R.m[1][1]) - R.m[2][2]);  // = 4y
    out = {(R.m[0][2] - R.m[2][0]) / y4, (R.m[0][1] + R.m[1][0]) / y4, 0.25f * y4, (R.m[1][2] + R.m[2][1]) / y4};
  } else {
    const float z4 = 2.0f * detmath::sqrt(((1.0f - R.m[0][0]) - R.m[1][1]) + R.m[2][2]);  // = 4z
    out = {(R.m[1][0] - R.m[0][1]) / z4, (R.m[0][2] + R.m[2][0]) / z4, (R.m[1][2] + R.m[2][1]) / z4, 0.25f * z4};
  }
  if (out.w < 0.0f) {
    out = {-out.w, -out.x, -out.y, -out.z};
  }
  return quat_normalize(out, q);
}

Status s2s2_to_rotation(const float z[6], Mat3* inertial_R_body) noexcept {
  if (z == nullptr || inertial_R_body == nullptr) {
    return Status::kInvalidArgument;
  }
  Vec3 u{z[0], z[1], z[2]};
  Vec3 v{z[3], z[4], z[5]};
  if (!finite3(u) || !finite3(v)) {
    return Status::kNotFinite;
  }
  float uu = dot(u, u);
  float vv = dot(v, v);
  // |u|^2 overflows for a finite u with a component above ~1e19, and
  // 1/|u| = 0 would make e1 zero: only the directions matter, so scale
  // such a vector by 2^-100 first (exact: a power of two).
  if (!detmath::is_finite(uu)) {
    u = scale(u, 0x1p-100f);
    uu = dot(u, u);
  }
  if (!detmath::is_finite(vv)) {
    v = scale(v, 0x1p-100f);
    vv = dot(v, v);
  }
  if (!(uu >= kMinNormSquared) || !(vv >= kMinNormSquared)) {
    return Status::kZeroNorm;
  }
  const Vec3 e1 = scale(u, 1.0f / detmath::sqrt(uu));
  const Vec3 v_unit = scale(v, 1.0f / detmath::sqrt(vv));
  // First projection; |w| = sin(angle(u, v)) decides parallelism.
  Vec3 w = sub(v_unit, scale(e1, dot(e1, v_unit)));
  const float sin_uv = norm(w);
  if (!(sin_uv >= kMinSinUV)) {
    return Status::kParallelVectors;
  }
  // Second projection removes the rounding left along e1 by the first.
  w = sub(w, scale(e1, dot(e1, w)));
  const Vec3 e2 = scale(w, 1.0f / norm(w));
  const Vec3 e3 = cross(e1, e2);
  *inertial_R_body = {{{e1.x, e2.x, e3.x}, {e1.y, e2.y, e3.y}, {e1.z, e2.z, e3.z}}};
  return Status::kOk;
}

Status so3_log(const Mat3& R, Vec3* rotation_vector) noexcept {
  if (rotation_vector == nullptr) {
    return Status::kInvalidArgument;
  }
  if (!all_finite(R)) {
    return Status::kNotFinite;
  }
  const Vec3 s = vee(R);  // sin(theta) n
  float c = 0.5f * (trace(R) - 1.0f);  // cos(theta)
  if (c > 1.0f) {
    c = 1.0f;
  } else if (c < -1.0f) {
    c = -1.0f;
  }
  const float sin_theta = norm(s);
  const float theta = detmath::atan2(sin_theta, c);

  if (c >= 0.0f) {
    if (sin_theta == 0.0f) {
      // Algorithm 1, theta = 0: no rotation, Omega = 0 whatever the axis.
      *rotation_vector = {0.0f, 0.0f, 0.0f};
      return Status::kOk;
    }
    // Algorithm 1, general branch: n = skew^-1(R - R^T) normalised.
    *rotation_vector = scale(s, theta / sin_theta);
    return Status::kOk;
  }

  // theta in (pi/2, pi]: sin(theta) is small near pi, so the axis comes from
  // the symmetric part, (R + R^T)/2 - c I = (1 - c) n n^T. Its largest
  // diagonal entry is >= (1 - c)/3 > 1/3, so that column is well conditioned.
  Mat3 M{};
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) {
      M.m[r][k] = 0.5f * (R.m[r][k] + R.m[k][r]);
    }
    M.m[r][r] = M.m[r][r] - c;
  }
  int k = 0;
  if (M.m[1][1] > M.m[k][k]) {
    k = 1;
  }
  if (M.m[2][2] > M.m[k][k]) {
    k = 2;
  }
  const Vec3 column{M.m[0][k], M.m[1][k], M.m[2][k]};
  Vec3 n = scale(column, 1.0f / norm(column));
  // Algorithm 1, theta = pi: n = normalise(column of R + I); below pi the
  // sign of n is the one that agrees with sin(theta) n.
  if (dot(n, s) < 0.0f) {
    n = scale(n, -1.0f);
  }
  *rotation_vector = scale(n, theta);
  return Status::kOk;
}

Status body_angular_velocity(const Mat3& inertial_R_body_t, const Mat3& inertial_R_body_t1, float dt,
                             Vec3* omega_body) noexcept {
  if (omega_body == nullptr) {
    return Status::kInvalidArgument;
  }
  if (!detmath::is_finite(dt) || !(dt > 0.0f)) {
    return Status::kNonPositiveTimeStep;
  }
  // body_t_R_body_t1 = R_t^T R_{t+1}: the increment in the frame of the body at t.
  const Mat3 body_t_R_body_t1 = matmul(transpose(inertial_R_body_t), inertial_R_body_t1);
  Vec3 rotation_vector{};
  const Status st = so3_log(body_t_R_body_t1, &rotation_vector);
  if (!ok(st)) {
    return st;
  }
  const Vec3 omega{rotation_vector.x / dt, rotation_vector.y / dt, rotation_vector.z / dt};
  // theta / dt overflows for a tiny (e.g. subnormal) dt.
  if (!detmath::is_finite(omega.x) || !detmath::is_finite(omega.y) || !detmath::is_finite(omega.z)) {
    return Status::kNotFinite;
  }
  *omega_body = omega;
  return Status::kOk;
}

}  // namespace rbd
