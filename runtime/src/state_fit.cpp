#include "rbd/state_fit.h"

#include "rbd/detmath.h"
#include "rbd/limits.h"
#include "rbd/so3.h"

namespace rbd {
namespace {

constexpr int kParams = 6;                  // small body rotation of frame 0 (3), rotation per frame (3)
constexpr float kProbe = 1.0f / 1024.0f;    // forward-difference step of each parameter (exact in binary)

// The robust cost of a frame with squared error e = ||R_fit - R||_F^2:
// Geman-McClure rho(e) = e / (1 + e / c), and its weight rho'(e) =
// 1 / (1 + e / c)^2 in the normal equations (iteratively reweighted least
// squares). c = kFitRobustScale; rational, so no logarithm is needed.
float robust_cost(float e) noexcept { return e / (1.0f + e / kFitRobustScale); }
float robust_weight(float e) noexcept {
  const float d = 1.0f + e / kFitRobustScale;
  return 1.0f / (d * d);
}

struct Params {
  float p[kParams];
};

// The cost, the Gauss-Newton matrix J^T J and the gradient J^T r at one
// parameter vector, and the trajectory's state at the last frame.
struct Linearisation {
  float cost;
  float H[kParams][kParams];
  float g[kParams];
  RigidBodyState first, last;
};

struct Problem {
  const Mat3* R_obs;
  const std::uint32_t* frame;  // the observations' frame numbers; null: consecutive
  std::uint32_t n;
  const Inertia* inertia;
  IntegratorConfig config;
  Quat q_first;
};

// Frames from observation 0 to observation i.
std::uint32_t frames_to(const Problem& pb, std::uint32_t i) noexcept {
  return pb.frame == nullptr ? i : pb.frame[i] - pb.frame[0];
}

// The initial state of the trajectory of parameters th: q_first turned by the
// body rotation (1, delta / 2) normalised, Pi = J (w / dt).
Status state_of(const Problem& pb, const Params& th, RigidBodyState* s) noexcept {
  const Quat q_delta{1.0f, 0.5f * th.p[0], 0.5f * th.p[1], 0.5f * th.p[2]};
  Quat q_unit{};
  Status st = quat_normalize(q_delta, &q_unit);
  if (ok(st)) {
    st = quat_normalize(quat_mul(pb.q_first, q_unit), &s->inertial_q_body);
  }
  const Vec3 omega_body{th.p[3] / pb.config.dt, th.p[4] / pb.config.dt, th.p[5] / pb.config.dt};
  s->pi_body = body_momentum_from_angular_velocity(omega_body, pb.inertia->J);
  return st;
}

// R(q) - R_obs, row-major, 9 numbers.
void residual(const Quat& q, const Mat3& R_obs, float r[9]) noexcept {
  const Mat3 R = quat_to_matrix(q);
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) {
      r[3 * a + b] = R.m[a][b] - R_obs.m[a][b];
    }
  }
}

// One output step of rollout(): config.substeps RK4 steps of dt / substeps.
Status advance(const Problem& pb, RigidBodyState* s) noexcept {
  const float h = pb.config.dt / static_cast<float>(pb.config.substeps);
  for (std::uint32_t k = 0; k < pb.config.substeps; ++k) {
    const Status st = rk4_step(*s, pb.inertia->J_inv, h, s);
    if (!ok(st)) {
      return st;
    }
  }
  return Status::kOk;
}

// Adds one frame to L: its robust cost, and its 9 Jacobian rows (forward
// differences of the probes' residuals r[1..6] against the base's r[0]) to
// the weighted normal equations.
void accumulate_frame(const float (&r)[kParams + 1][9], Linearisation* L) noexcept {
  float frame_error = 0.0f;
  for (int e = 0; e < 9; ++e) {
    frame_error = frame_error + r[0][e] * r[0][e];
  }
  L->cost = L->cost + robust_cost(frame_error);
  const float w = robust_weight(frame_error);
  for (int e = 0; e < 9; ++e) {
    float col[kParams];
    for (int j = 0; j < kParams; ++j) {
      col[j] = (r[j + 1][e] - r[0][e]) / kProbe;
    }
    for (int a = 0; a < kParams; ++a) {
      L->g[a] = L->g[a] + w * (col[a] * r[0][e]);
      for (int b = 0; b < kParams; ++b) {
        L->H[a][b] = L->H[a][b] + w * (col[a] * col[b]);
      }
    }
  }
}

// The trajectory of th and of its 6 probes th + kProbe e_j, frame by frame in
// lock step, so that each frame's Jacobian rows are used and forgotten.
Status linearise(const Problem& pb, const Params& th, Linearisation* out) noexcept {
  RigidBodyState s[kParams + 1];
  for (int j = 0; j <= kParams; ++j) {
    Params probe = th;
    if (j > 0) {
      probe.p[j - 1] = probe.p[j - 1] + kProbe;
    }
    const Status st = state_of(pb, probe, &s[j]);
    if (!ok(st)) {
      return st;
    }
  }
  Linearisation L{};
  L.first = s[0];
  for (std::uint32_t i = 0; i < pb.n; ++i) {
    const std::uint32_t steps = i > 0 ? frames_to(pb, i) - frames_to(pb, i - 1u) : 0u;
    for (std::uint32_t k = 0; k < steps; ++k) {
      for (int j = 0; j <= kParams; ++j) {
        const Status st = advance(pb, &s[j]);
        if (!ok(st)) {
          return st;
        }
      }
    }
    float r[kParams + 1][9];
    for (int j = 0; j <= kParams; ++j) {
      residual(s[j].inertial_q_body, pb.R_obs[i], r[j]);
    }
    accumulate_frame(r, &L);
  }
  L.last = s[0];
  if (!detmath::is_finite(L.cost)) {
    return Status::kNotFinite;
  }
  *out = L;
  return Status::kOk;
}

// Solves (H + lambda diag(H)) x = -g by Cholesky; false where the damped
// matrix is not positive definite (the step is then not taken).
bool damped_step(const Linearisation& L, float lambda, Params* x) noexcept {
  float A[kParams][kParams];
  for (int a = 0; a < kParams; ++a) {
    for (int b = 0; b < kParams; ++b) {
      A[a][b] = L.H[a][b];
    }
    A[a][a] = A[a][a] + lambda * (L.H[a][a] + 1e-9f);
  }
  // A = C C^T, C lower triangular, in place.
  for (int j = 0; j < kParams; ++j) {
    float d = A[j][j];
    for (int k = 0; k < j; ++k) {
      d = d - A[j][k] * A[j][k];
    }
    if (!(d > 0.0f) || !detmath::is_finite(d)) {
      return false;
    }
    A[j][j] = detmath::sqrt(d);
    for (int i = j + 1; i < kParams; ++i) {
      float v = A[i][j];
      for (int k = 0; k < j; ++k) {
        v = v - A[i][k] * A[j][k];
      }
      A[i][j] = v / A[j][j];
    }
  }
  float y[kParams] = {};
  for (int i = 0; i < kParams; ++i) {
    float v = -L.g[i];
    for (int k = 0; k < i; ++k) {
      v = v - A[i][k] * y[k];
    }
    y[i] = v / A[i][i];
  }
  for (int i = kParams - 1; i >= 0; --i) {
    float v = y[i];
    for (int k = i + 1; k < kParams; ++k) {
      v = v - A[k][i] * x->p[k];
    }
    x->p[i] = v / A[i][i];
  }
  for (int i = 0; i < kParams; ++i) {
    if (!detmath::is_finite(x->p[i])) {
      return false;
    }
  }
  return true;
}

// kFitIterations Levenberg-Marquardt steps from theta (whose linearisation
// is L); theta and L end at the best point found.
void levenberg_marquardt(const Problem& pb, Params* theta, Linearisation* L) noexcept {
  float lambda = 1e-3f;
  for (std::uint32_t it = 0; it < kFitIterations; ++it) {
    Params step{};
    bool better = false;
    if (damped_step(*L, lambda, &step)) {
      Params candidate = *theta;
      for (int j = 0; j < kParams; ++j) {
        candidate.p[j] = candidate.p[j] + step.p[j];
      }
      Linearisation next{};
      // A candidate whose rollout fails is a step not taken, not an error.
      if (ok(linearise(pb, candidate, &next)) && next.cost < L->cost) {
        *theta = candidate;
        *L = next;
        better = true;
      }
    }
    lambda = better ? lambda * 0.3f : lambda * 10.0f;
  }
}

// Start j >= 1: the rate of frames a, a + 1 (a = round(j (n - 2) / (kFitStarts - 1))),
// carried back to frame 0 under J (torque-free motion reversed is torque-free
// motion with Pi -> -Pi), so a fit whose first frames are wrong still starts
// near the trajectory of the others. Sets pb->q_first and theta.
Status carried_back_start(Problem* pb, std::uint32_t j, Params* theta) noexcept {
  const std::uint32_t n = pb->n;
  const std::uint32_t d = kFitStarts - 1u;
  std::uint32_t a = (2u * j * (n - 2u) + d) / (2u * d);
  a = a < 1u ? 1u : a;
  Vec3 w{};
  Status st = so3_log(matmul(transpose(pb->R_obs[a]), pb->R_obs[a + 1u]), &w);
  RigidBodyState s{};
  if (ok(st)) {
    st = shepperd_quaternion(pb->R_obs[a], &s.inertial_q_body);
  }
  if (!ok(st)) {
    return st;
  }
  Vec3 omega{w.x / pb->config.dt, w.y / pb->config.dt, w.z / pb->config.dt};
  const std::uint32_t gap = frames_to(*pb, a + 1u) - frames_to(*pb, a);
  if (gap > 1u) {
    omega = scale(omega, 1.0f / static_cast<float>(gap));
  }
  s.pi_body = scale(body_momentum_from_angular_velocity(omega, pb->inertia->J), -1.0f);
  const std::uint32_t back = frames_to(*pb, a);
  for (std::uint32_t i = 0; i < back; ++i) {
    st = advance(*pb, &s);
    if (!ok(st)) {
      return st;
    }
  }
  pb->q_first = s.inertial_q_body;
  const Vec3 w0 = scale(body_angular_velocity_from_momentum(s.pi_body, pb->inertia->J_inv), -pb->config.dt);
  *theta = Params{{0.0f, 0.0f, 0.0f, w0.x, w0.y, w0.z}};
  return Status::kOk;
}

// Frame numbers strictly increasing, spanning at most kMaxFitFrames frames.
bool frames_ok(const std::uint32_t* frame, std::uint32_t n) noexcept {
  if (frame == nullptr) {
    return true;
  }
  for (std::uint32_t i = 1; i < n; ++i) {
    if (frame[i] <= frame[i - 1u]) {
      return false;
    }
  }
  return frame[n - 1u] - frame[0] < kMaxFitFrames;
}

Status fit_frames(const Mat3* inertial_R_body, const std::uint32_t* frame, std::uint32_t n_frames,
                  const Inertia& inertia, const IntegratorConfig& config, StateFit* out) noexcept {
  if (inertial_R_body == nullptr || out == nullptr || n_frames < 3u || n_frames > kMaxFitFrames ||
      config.substeps == 0u || config.substeps > kMaxSubsteps || !frames_ok(frame, n_frames)) {
    return Status::kInvalidArgument;
  }
  if (!detmath::is_finite(config.dt) || !(config.dt > 0.0f)) {
    return Status::kNonPositiveTimeStep;
  }
  for (std::uint32_t i = 0; i < n_frames; ++i) {
    if (!all_finite(inertial_R_body[i])) {
      return Status::kNotFinite;
    }
  }
  Problem pb{inertial_R_body, frame, n_frames, &inertia, config, {}};
  Status st = shepperd_quaternion(inertial_R_body[0], &pb.q_first);
  const std::uint32_t m = (n_frames - 1u) / 4u > 0u ? (n_frames - 1u) / 4u : 1u;
  Vec3 chord{};
  if (ok(st)) {
    st = so3_log(matmul(transpose(inertial_R_body[0]), inertial_R_body[m]), &chord);
  }
  if (!ok(st)) {
    return st;
  }
  const float per_frame = 1.0f / static_cast<float>(frames_to(pb, m));
  Params theta{{0.0f, 0.0f, 0.0f, chord.x * per_frame, chord.y * per_frame, chord.z * per_frame}};
  Linearisation L{};
  st = linearise(pb, theta, &L);
  if (!ok(st)) {
    return st;
  }
  const float initial_cost = L.cost;
  levenberg_marquardt(pb, &theta, &L);
  // The other starts; a start whose rollout fails is skipped. The lowest
  // cost wins, the earlier start on a tie.
  for (std::uint32_t j = 1; j < kFitStarts; ++j) {
    Problem other = pb;
    Params theta_j{};
    Linearisation L_j{};
    if (!ok(carried_back_start(&other, j, &theta_j)) || !ok(linearise(other, theta_j, &L_j))) {
      continue;
    }
    levenberg_marquardt(other, &theta_j, &L_j);
    if (L_j.cost < L.cost) {
      L = L_j;
    }
  }
  out->first = L.first;
  out->last = L.last;
  out->cost = L.cost;
  out->initial_cost = initial_cost;
  return Status::kOk;
}

}  // namespace

Status fit_state(const Mat3* inertial_R_body, std::uint32_t n_frames, const Inertia& inertia,
                 const IntegratorConfig& config, StateFit* fit) noexcept {
  return fit_frames(inertial_R_body, nullptr, n_frames, inertia, config, fit);
}

Status fit_state_frames(const Mat3* inertial_R_body, const std::uint32_t* frame, std::uint32_t n_frames,
                        const Inertia& inertia, const IntegratorConfig& config, StateFit* fit) noexcept {
  if (frame == nullptr) {
    return Status::kInvalidArgument;
  }
  return fit_frames(inertial_R_body, frame, n_frames, inertia, config, fit);
}

}  // namespace rbd
