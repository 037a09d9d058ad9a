#include "rbd/attitude_filter.h"

#include "rbd/detmath.h"
#include "rbd/limits.h"
#include "rbd/so3.h"

namespace rbd {
namespace {

constexpr int N = kFilterStates;
using Mat6 = float[N][N];

// The scalar part below which the error quaternion is counted a half turn:
// |a| = 2 |v| / w would exceed about 2000 rad (the error is within 0.06 deg
// of 180 deg), and no Gaussian gate could accept it.
constexpr float kMinErrorScalar = 1e-3f;
// The Mahalanobis distance^2 reported for such a measurement.
constexpr float kHalfTurnMahalanobis2 = 3.0e38f;

bool finite6(const Mat6& A) noexcept {
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) {
      if (!detmath::is_finite(A[i][j])) {
        return false;
      }
    }
  }
  return true;
}

void copy6(const Mat6& A, Mat6& B) noexcept {
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) {
      B[i][j] = A[i][j];
    }
  }
}

// C = A B, each sum over k = 0 .. 5 in order.
void mul6(const Mat6& A, const Mat6& B, Mat6& C) noexcept {
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) {
      float s = 0.0f;
      for (int k = 0; k < N; ++k) {
        s += A[i][k] * B[k][j];
      }
      C[i][j] = s;
    }
  }
}

// C = A B^T.
void mul6_transposed(const Mat6& A, const Mat6& B, Mat6& C) noexcept {
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) {
      float s = 0.0f;
      for (int k = 0; k < N; ++k) {
        s += A[i][k] * B[j][k];
      }
      C[i][j] = s;
    }
  }
}

void symmetrise(Mat6& A) noexcept {
  for (int i = 0; i < N; ++i) {
    for (int j = i + 1; j < N; ++j) {
      const float m = 0.5f * (A[i][j] + A[j][i]);
      A[i][j] = m;
      A[j][i] = m;
    }
  }
}

void set_block(Mat6& A, int row, int col, const Mat3& B) noexcept {
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      A[row + i][col + j] = B.m[i][j];
    }
  }
}

// The inverse of a symmetric 3 x 3 matrix by its adjugate; false where the
// determinant is not positive and finite (S is positive definite).
bool inverse_spd3(const Mat3& S, Mat3* S_inv) noexcept {
  const float (&m)[3][3] = S.m;
  const float c00 = m[1][1] * m[2][2] - m[1][2] * m[2][1];
  const float c01 = m[1][2] * m[2][0] - m[1][0] * m[2][2];
  const float c02 = m[1][0] * m[2][1] - m[1][1] * m[2][0];
  const float det = (m[0][0] * c00 + m[0][1] * c01) + m[0][2] * c02;
  if (!(det > 0.0f) || !detmath::is_finite(det)) {
    return false;
  }
  const float inv = 1.0f / det;
  Mat3 r{};
  r.m[0][0] = c00 * inv;
  r.m[0][1] = (m[0][2] * m[2][1] - m[0][1] * m[2][2]) * inv;
  r.m[0][2] = (m[0][1] * m[1][2] - m[0][2] * m[1][1]) * inv;
  r.m[1][0] = c01 * inv;
  r.m[1][1] = (m[0][0] * m[2][2] - m[0][2] * m[2][0]) * inv;
  r.m[1][2] = (m[0][2] * m[1][0] - m[0][0] * m[1][2]) * inv;
  r.m[2][0] = c02 * inv;
  r.m[2][1] = (m[0][1] * m[2][0] - m[0][0] * m[2][1]) * inv;
  r.m[2][2] = (m[0][0] * m[1][1] - m[0][1] * m[1][0]) * inv;
  *S_inv = r;
  return all_finite(r);
}

// q (x) dq(a), dq(a) = (1, a / 2) normalised.
Status apply_attitude_error(const Quat& q, const Vec3& a, Quat* out) noexcept {
  Quat dq{};
  Status st = quat_normalize(Quat{1.0f, 0.5f * a.x, 0.5f * a.y, 0.5f * a.z}, &dq);
  if (ok(st)) {
    st = quat_normalize(quat_mul(q, dq), out);
  }
  return st;
}

bool finite_state(const RigidBodyState& s) noexcept {
  const Quat& q = s.inertial_q_body;
  return detmath::is_finite(q.w) && detmath::is_finite(q.x) && detmath::is_finite(q.y) && detmath::is_finite(q.z) &&
         detmath::is_finite(s.pi_body.x) && detmath::is_finite(s.pi_body.y) && detmath::is_finite(s.pi_body.z);
}

}  // namespace

Status check_filter_noise(const FilterNoise& noise) noexcept {
  if (!detmath::is_finite(noise.measurement_sigma) || !detmath::is_finite(noise.process_attitude) ||
      !detmath::is_finite(noise.process_momentum) || !detmath::is_finite(noise.gate)) {
    return Status::kNotFinite;
  }
  if (!(noise.measurement_sigma > 0.0f) || noise.process_attitude < 0.0f || noise.process_momentum < 0.0f ||
      !(noise.gate > 0.0f)) {
    return Status::kInvalidArgument;
  }
  return Status::kOk;
}

Status filter_init(const RigidBodyState& initial, float sigma_attitude, float sigma_momentum,
                   AttitudeFilter* filter) noexcept {
  if (filter == nullptr) {
    return Status::kInvalidArgument;
  }
  if (!finite_state(initial) || !detmath::is_finite(sigma_attitude) || !detmath::is_finite(sigma_momentum)) {
    return Status::kNotFinite;
  }
  if (!(sigma_attitude > 0.0f) || !(sigma_momentum > 0.0f)) {
    return Status::kNotPositiveDefinite;
  }
  AttitudeFilter f{};
  const Status st = quat_normalize(initial.inertial_q_body, &f.estimate.inertial_q_body);
  if (!ok(st)) {
    return st;
  }
  f.estimate.pi_body = initial.pi_body;
  for (int i = 0; i < N; ++i) {
    const float s = i < 3 ? sigma_attitude : sigma_momentum;
    f.P[i][i] = s * s;
  }
  *filter = f;
  return Status::kOk;
}

void filter_transition(const Vec3& pi_body, const Mat3& J_inv, float h, float Phi[kFilterStates][kFilterStates]) noexcept {
  const Vec3 w = body_angular_velocity_from_momentum(pi_body, J_inv);
  const Mat3 W = hat(w);
  const Mat3 G = matmul(hat(pi_body), J_inv);
  Mat3 minus_W{};
  Mat3 G_minus_W{};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      minus_W.m[i][j] = -W.m[i][j];
      G_minus_W.m[i][j] = G.m[i][j] - W.m[i][j];
    }
  }
  Mat6 F{};
  set_block(F, 0, 0, minus_W);
  set_block(F, 0, 3, J_inv);
  set_block(F, 3, 3, G_minus_W);
  Mat6 F2{};
  mul6(F, F, F2);
  const float half_h2 = 0.5f * h * h;
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) {
      Phi[i][j] = ((i == j ? 1.0f : 0.0f) + F[i][j] * h) + F2[i][j] * half_h2;
    }
  }
}

Status filter_propagate(const Inertia& inertia, const IntegratorConfig& config, const FilterNoise& noise,
                        AttitudeFilter* filter) noexcept {
  if (filter == nullptr || config.substeps == 0u || config.substeps > kMaxSubsteps) {
    return Status::kInvalidArgument;
  }
  Status st = check_filter_noise(noise);
  if (!ok(st)) {
    return st;
  }
  if (!(config.dt > 0.0f)) {
    return Status::kNonPositiveTimeStep;
  }
  const float h = config.dt / static_cast<float>(config.substeps);
  st = check_step_rotation(filter->estimate.pi_body, inertia.J_inv, h);
  if (!ok(st)) {
    return st;
  }
  RigidBodyState x = filter->estimate;
  Mat6 P{};
  copy6(filter->P, P);
  for (std::uint32_t s = 0; s < config.substeps; ++s) {
    Mat6 Phi{};
    filter_transition(x.pi_body, inertia.J_inv, h, Phi);
    Mat6 T{};
    mul6(Phi, P, T);
    mul6_transposed(T, Phi, P);
    for (int i = 0; i < N; ++i) {
      P[i][i] += (i < 3 ? noise.process_attitude : noise.process_momentum) * h;
    }
    RigidBodyState next{};
    st = rk4_step(x, inertia.J_inv, h, &next);
    if (!ok(st)) {
      return st;
    }
    x = next;
  }
  symmetrise(P);
  if (!finite6(P)) {
    return Status::kNotFinite;
  }
  filter->estimate = x;
  copy6(P, filter->P);
  ++filter->steps_since_update;
  return Status::kOk;
}

namespace {

// The innovation a of conj(q^) (x) q(R_m), the sign chosen with a
// non-negative scalar part; false where the error is a half turn (its
// scalar part below kMinErrorScalar), where a is unbounded.
bool innovation_of(const Quat& q_hat, const Quat& q_m, Vec3* a) noexcept {
  Quat dq = quat_mul(quat_conj(q_hat), q_m);
  if (dq.w < 0.0f) {
    dq = Quat{-dq.w, -dq.x, -dq.y, -dq.z};
  }
  if (dq.w < kMinErrorScalar) {
    return false;
  }
  const float two_over_w = 2.0f / dq.w;
  *a = Vec3{dq.x * two_over_w, dq.y * two_over_w, dq.z * two_over_w};
  return true;
}

// S^-1 for S = P_aa + r2 I; false where S cannot be inverted.
bool innovation_covariance_inverse(const Mat6& P, float r2, Mat3* S_inv) noexcept {
  Mat3 S{};
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      S.m[i][j] = P[i][j] + (i == j ? r2 : 0.0f);
    }
  }
  return inverse_spd3(S, S_inv);
}

// The corrected estimate and the Joseph-form covariance for gain K = P H^T S^-1.
Status corrected(const AttitudeFilter& f, const Mat3& S_inv, const Vec3& a, float r2, RigidBodyState* e,
                 Mat6& P) noexcept {
  float K[N][3];
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < 3; ++j) {
      K[i][j] = (f.P[i][0] * S_inv.m[0][j] + f.P[i][1] * S_inv.m[1][j]) + f.P[i][2] * S_inv.m[2][j];
    }
  }
  float x[N];
  for (int i = 0; i < N; ++i) {
    x[i] = (K[i][0] * a.x + K[i][1] * a.y) + K[i][2] * a.z;
  }
  const Status st = apply_attitude_error(f.estimate.inertial_q_body, Vec3{x[0], x[1], x[2]}, &e->inertial_q_body);
  if (!ok(st)) {
    return st;
  }
  e->pi_body = add(f.estimate.pi_body, Vec3{x[3], x[4], x[5]});
  // Joseph form: (I - K H) P (I - K H)^T + sigma^2 K K^T.
  Mat6 IKH{};
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) {
      IKH[i][j] = (i == j ? 1.0f : 0.0f) - (j < 3 ? K[i][j] : 0.0f);
    }
  }
  Mat6 T{};
  mul6(IKH, f.P, T);
  mul6_transposed(T, IKH, P);
  for (int i = 0; i < N; ++i) {
    for (int j = 0; j < N; ++j) {
      P[i][j] += r2 * ((K[i][0] * K[j][0] + K[i][1] * K[j][1]) + K[i][2] * K[j][2]);
    }
  }
  symmetrise(P);
  return finite_state(*e) && finite6(P) ? Status::kOk : Status::kNotFinite;
}

// A measurement gated out: the counter, and the innovation for the caller.
Status reject(const FilterInnovation& info, AttitudeFilter* filter, FilterInnovation* innovation) noexcept {
  ++filter->rejected;
  if (innovation != nullptr) {
    *innovation = info;
  }
  return Status::kOk;
}

}  // namespace

Status filter_update(const Mat3& inertial_R_body_measured, const FilterNoise& noise, AttitudeFilter* filter,
                     FilterInnovation* innovation) noexcept {
  if (filter == nullptr) {
    return Status::kInvalidArgument;
  }
  Status st = check_filter_noise(noise);
  if (!ok(st)) {
    return st;
  }
  if (!all_finite(inertial_R_body_measured)) {
    return Status::kNotFinite;
  }
  Quat q_m{};
  st = shepperd_quaternion(inertial_R_body_measured, &q_m);
  if (!ok(st)) {
    return st;
  }
  FilterInnovation info{};
  if (!innovation_of(filter->estimate.inertial_q_body, q_m, &info.a)) {
    info.mahalanobis2 = kHalfTurnMahalanobis2;
    return reject(info, filter, innovation);
  }
  const float r2 = noise.measurement_sigma * noise.measurement_sigma;
  Mat3 S_inv{};
  if (!innovation_covariance_inverse(filter->P, r2, &S_inv)) {
    return Status::kNotPositiveDefinite;
  }
  info.mahalanobis2 = dot(info.a, matvec(S_inv, info.a));
  if (!detmath::is_finite(info.mahalanobis2)) {
    return Status::kNotFinite;
  }
  if (info.mahalanobis2 > noise.gate) {
    return reject(info, filter, innovation);
  }
  RigidBodyState e{};
  Mat6 P{};
  st = corrected(*filter, S_inv, info.a, r2, &e, P);
  if (!ok(st)) {
    return st;
  }
  filter->estimate = e;
  copy6(P, filter->P);
  ++filter->updates;
  filter->steps_since_update = 0;
  info.accepted = true;
  if (innovation != nullptr) {
    *innovation = info;
  }
  return Status::kOk;
}

}  // namespace rbd
