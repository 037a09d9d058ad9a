// The rotation group SO(3): conversions, the S^2 x S^2 map and the log map.
//
// Frames are in the names: inertial_R_body maps body-frame coordinates to
// inertial coordinates, v_inertial = inertial_R_body * v_body, and the
// quaternion inertial_q_body is the same rotation (R(q) v = q (x) v (x) q*).
#pragma once

#include "rbd/linalg.h"
#include "rbd/status.h"

namespace rbd {

// q / |q|. kZeroNorm if |q|^2 < 1e-24, kNotFinite on NaN/Inf.
Status quat_normalize(const Quat& q, Quat* unit_q) noexcept;

// R(q) for a unit quaternion q:
//   [1-2(y^2+z^2)  2(xy-wz)      2(xz+wy)    ]
//   [2(xy+wz)      1-2(x^2+z^2)  2(yz-wx)    ]
//   [2(xz-wy)      2(yz+wx)      1-2(x^2+y^2)]
Mat3 quat_to_matrix(const Quat& q) noexcept;

// Shepperd's method (matrix -> quaternion): of 4w^2 = 1 + tr R and
// 4x^2 = 1 + 2 R00 - tr R (and y, z alike) take the largest, so the one
// square root is of a number >= 1/4 and the division is well conditioned;
// the other three components come from sums/differences of off-diagonal
// pairs. The result is normalised (so a slightly non-orthogonal input still
// gives a unit quaternion) and has w >= 0 (q and -q are the same rotation).
// kNotFinite on NaN/Inf.
Status shepperd_quaternion(const Mat3& R, Quat* q) noexcept;

// The paper's S^2 x S^2 parameterisation, from the encoder's 6 numbers
// z = (u, v) to a rotation by Gram-Schmidt:
//   e1 = u/|u|,  e2 = normalise(v - (e1.v) e1),  e3 = e1 x e2,
//   inertial_R_body = [e1 e2 e3]  (e_i are the columns).
// The projection of v is done twice ("twice is enough"), so e1.e2 stays at
// rounding level even for nearly parallel u, v.
// kZeroNorm if |u| or |v| < 1e-12; kParallelVectors if the angle between u
// and v is below 1e-5 rad (sin < 1e-5); kNotFinite on NaN/Inf.
Status s2s2_to_rotation(const float z[6], Mat3* inertial_R_body) noexcept;

// log: SO(3) -> R^3, the rotation vector theta * n with theta in [0, pi],
// R = exp(hat(theta n)). The branches are those of the paper's Algorithm 1:
//   s = vee(R - R^T)/2 = sin(theta) n,  c = (tr R - 1)/2 = cos(theta),
//   theta = atan2(|s|, c)            (accurate at both ends, unlike acos(c)),
//   theta = 0  (s = 0, c > 0):  the zero vector;
//   0 < theta <= pi/2:          n = s/|s|;
//   pi/2 < theta <= pi:         n from the largest column of
//                               (R + R^T)/2 - c I = (1 - c) n n^T, signed so
//                               that n.s >= 0; at theta = pi exactly (s = 0)
//                               this is the paper's column of R + I.
// kNotFinite on NaN/Inf.
Status so3_log(const Mat3& R, Vec3* rotation_vector) noexcept;

// Body angular velocity from two orientations dt apart, assuming constant
// Omega over the interval (R_{t+1} = R_t exp(dt hat(Omega))):
//   omega_body = log(R_t^T R_{t+1}) / dt.
// kNonPositiveTimeStep if dt <= 0 (or not finite), kNotFinite on NaN/Inf in
// the input or the result (theta / dt overflows for a tiny dt).
Status body_angular_velocity(const Mat3& inertial_R_body_t, const Mat3& inertial_R_body_t1, float dt,
                             Vec3* omega_body) noexcept;

}  // namespace rbd
