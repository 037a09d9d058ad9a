// Golden bit patterns of the flight runtime: the computations and their
// committed hashes, shared by every target.
//
// The same code runs in the GoogleTest suite (tests/unit/determinism_test.cpp,
// on the host and under qemu-user for each Linux cross target) and in the
// bare-metal image (firmware_examples/cortex_m_qemu), so one set of committed
// values is checked on every compiler, -O level and CPU. The expected hashes
// are the contract: a target that disagrees has found a determinism bug; a
// change to a value needs a commit that says why.
//
// Heap-free and library-free on purpose (no std::vector, no gtest, no stdio):
// every buffer is a fixed-size array the caller owns, every loop has a
// compile-time bound.
#pragma once

#include <cstdint>
#include <cstring>

#include "rbd/attitude_filter.h"
#include "rbd/attitude_tracker.h"
#include "rbd/detmath.h"
#include "rbd/dynamics.h"
#include "rbd/so3.h"
#include "rbd/state_fit.h"
#include "rbd/status.h"

namespace rbd_golden {

// FNV-1a 64 over the bit patterns of floats (little-endian byte order of the
// IEEE 754 encoding, whatever the CPU's): a hash that changes with any bit.
class BitHash {
 public:
  void add(float f) noexcept {
    std::uint32_t bits = 0;
    std::memcpy(&bits, &f, sizeof bits);
    for (int i = 0; i < 4; ++i) {
      hash_ ^= (bits >> (8 * i)) & 0xffu;
      hash_ *= 0x100000001b3ull;
    }
  }
  std::uint64_t value() const noexcept { return hash_; }

 private:
  std::uint64_t hash_ = 0xcbf29ce484222325ull;
};

// The committed values (produced on x86-64 by gcc 12 -O3, gcc -O0 and
// clang-14 -O2, which agree).
inline constexpr std::uint64_t kRolloutHash = 0x126e7060b8b58ff0ull;
inline constexpr std::uint64_t kSo3Hash = 0xb7eaa04a65965558ull;
inline constexpr std::uint64_t kDetmathHash = 0xe94bc43a65972ff9ull;
inline constexpr std::uint64_t kStateFitHash = 0x17002d9f5422dc85ull;
inline constexpr std::uint64_t kAttitudeFilterHash = 0x969b62fb3a5b731dull;
inline constexpr std::uint64_t kAttitudeTrackerHash = 0x5498ef2b8d38bc73ull;

inline constexpr std::uint32_t kRolloutSteps = 1000;

// A hash and the first non-ok status of a runtime call that must succeed
// (kOk if all did). The hash is computed to the end either way, so a failing
// target still reports what it got.
struct Outcome {
  std::uint64_t hash;
  rbd::Status status;
};

constexpr std::uint32_t kSeenFrames = 24;
struct SeenPrism {
  rbd::Inertia inertia;
  rbd::IntegratorConfig config;
  rbd::RigidBodyState initial;
  rbd::Mat3 seen[kSeenFrames];
};

// Caller-owned memory for the checks (29 KB; static storage on bare metal).
struct Workspace {
  rbd::RigidBodyState rollout[kRolloutSteps];
  SeenPrism prism;
};

namespace detail {
inline void keep_first_failure(rbd::Status s, rbd::Status* first) noexcept {
  if (*first == rbd::Status::kOk) {
    *first = s;
  }
}
}  // namespace detail

// The uniform prism tumbling about a generic axis, 1,000 steps of 1e-3 s;
// hashes q and Pi of every step.
inline Outcome rollout_hash(Workspace& ws) noexcept {
  rbd::Status first = rbd::Status::kOk;
  rbd::Inertia inertia{};
  const rbd::Mat3 J{{{0.41666666f, 0.0f, 0.0f}, {0.0f, 1.4166666f, 0.0f}, {0.0f, 0.0f, 1.6666666f}}};
  detail::keep_first_failure(rbd::make_inertia(J, &inertia), &first);
  const rbd::RigidBodyState initial{{0.5f, -0.5f, 0.5f, 0.5f}, {28.0f, 30.0f, -28.5f}};
  detail::keep_first_failure(rbd::rollout(initial, inertia, {1e-3f, 1}, kRolloutSteps, ws.rollout, kRolloutSteps),
                             &first);
  BitHash h;
  for (std::uint32_t i = 0; i < kRolloutSteps; ++i) {
    const rbd::RigidBodyState& s = ws.rollout[i];
    h.add(s.inertial_q_body.w);
    h.add(s.inertial_q_body.x);
    h.add(s.inertial_q_body.y);
    h.add(s.inertial_q_body.z);
    h.add(s.pi_body.x);
    h.add(s.pi_body.y);
    h.add(s.pi_body.z);
  }
  return {h.value(), first};
}

// A fixed sweep of encoder-like 6-vectors through S^2 x S^2, Shepperd, the
// log map and the two-frame velocity. A degenerate input (s2s2 status not
// ok) is part of the sweep and hashes as -1.
inline Outcome so3_hash() noexcept {
  rbd::Status first = rbd::Status::kOk;
  BitHash h;
  rbd::Mat3 previous = rbd::identity();
  for (int i = 0; i < 2000; ++i) {
    const float t = static_cast<float>(i) * 0.01f;
    // Inputs from exact float operations only (no libm), so the inputs are
    // the same bits everywhere too.
    const float z[6] = {1.0f - t * 0.5f, t * t * 0.1f - 1.0f, 0.3f + t, -t, 2.0f - t * 0.25f, t * 0.75f - 0.5f};
    rbd::Mat3 R{};
    if (rbd::s2s2_to_rotation(z, &R) != rbd::Status::kOk) {
      h.add(-1.0f);
      continue;
    }
    rbd::Quat q{};
    detail::keep_first_failure(rbd::shepperd_quaternion(R, &q), &first);
    rbd::Vec3 omega{};
    detail::keep_first_failure(rbd::body_angular_velocity(previous, R, 1e-3f, &omega), &first);
    const float values[7] = {q.w, q.x, q.y, q.z, omega.x, omega.y, omega.z};
    for (float f : values) {
      h.add(f);
    }
    previous = R;
  }
  return {h.value(), first};
}

// acos, atan2 and atan of the runtime's detmath at 10,001 points each.
inline Outcome detmath_hash() noexcept {
  BitHash h;
  for (int i = -5000; i <= 5000; ++i) {
    const float x = static_cast<float>(i) / 5000.0f;
    h.add(rbd::detmath::acos(x));
    h.add(rbd::detmath::atan2(x, 1.0f - x * x * 0.5f));
    h.add(rbd::detmath::atan(x * 300.0f));
  }
  return {h.value(), rbd::Status::kOk};
}

// Fills ws.prism: 24 attitudes of the prism's rollout, each turned by a small
// rotation made of exact integer and float operations, so that they are the
// same bits everywhere: the measurements of the state fit's and the
// filter's checks.
inline void seen_prism(Workspace& ws, rbd::Status* first) noexcept {
  SeenPrism* p = &ws.prism;
  const rbd::Mat3 J{{{0.41666666f, 0.0f, 0.0f}, {0.0f, 1.4166666f, 0.0f}, {0.0f, 0.0f, 1.6666666f}}};
  detail::keep_first_failure(rbd::make_inertia(J, &p->inertia), first);
  p->config = {1e-3f, 2};
  p->initial = {{0.5f, -0.5f, 0.5f, 0.5f}, {28.0f, 30.0f, -28.5f}};
  detail::keep_first_failure(rbd::rollout(p->initial, p->inertia, p->config, kSeenFrames - 1, ws.rollout, kRolloutSteps),
                             first);
  for (std::uint32_t i = 0; i < kSeenFrames; ++i) {
    std::uint32_t x = 2654435761u * (i + 1u);
    float turn[3];
    for (float& t : turn) {
      x ^= x >> 15;
      x *= 0x2c1b3c6du;
      x ^= x >> 12;
      t = static_cast<float>(x % 2001u) / 20000.0f - 0.05f;  // [-0.05, 0.05]
    }
    rbd::Quat small{};
    detail::keep_first_failure(rbd::quat_normalize({1.0f, turn[0], turn[1], turn[2]}, &small), first);
    const rbd::Quat q = i == 0 ? p->initial.inertial_q_body : ws.rollout[i - 1].inertial_q_body;
    p->seen[i] = rbd::quat_to_matrix(rbd::quat_mul(q, small));
  }
}

inline void add_state(BitHash* h, const rbd::RigidBodyState& s) noexcept {
  h->add(s.inertial_q_body.w);
  h->add(s.inertial_q_body.x);
  h->add(s.inertial_q_body.y);
  h->add(s.inertial_q_body.z);
  h->add(s.pi_body.x);
  h->add(s.pi_body.y);
  h->add(s.pi_body.z);
}

// The state fitted (rbd/state_fit.h) to the 24 attitudes above; hashes the
// fitted states at the first and last frame and the two costs.
inline Outcome state_fit_hash(Workspace& ws) noexcept {
  rbd::Status first = rbd::Status::kOk;
  seen_prism(ws, &first);
  const SeenPrism& p = ws.prism;
  rbd::StateFit fit{};
  detail::keep_first_failure(rbd::fit_state(p.seen, kSeenFrames, p.inertia, p.config, &fit), &first);
  BitHash h;
  add_state(&h, fit.first);
  add_state(&h, fit.last);
  h.add(fit.cost);
  h.add(fit.initial_cost);
  return {h.value(), first};
}

// The attitude filter (rbd/attitude_filter.h) over the same attitudes: started
// from the two-frame state of frames 0 and 1, then frame by frame, every
// fifth frame missing and frame 13 turned half a turn (gated out); hashes the
// estimate, the covariance and the innovations after every frame.
inline Outcome attitude_filter_hash(Workspace& ws) noexcept {
  rbd::Status first = rbd::Status::kOk;
  seen_prism(ws, &first);
  const SeenPrism& p = ws.prism;
  rbd::Vec3 omega{};
  detail::keep_first_failure(rbd::body_angular_velocity(p.seen[0], p.seen[1], p.config.dt, &omega), &first);
  rbd::RigidBodyState start{};
  detail::keep_first_failure(rbd::shepperd_quaternion(p.seen[1], &start.inertial_q_body), &first);
  start.pi_body = rbd::body_momentum_from_angular_velocity(omega, p.inertia.J);
  rbd::AttitudeFilter f{};
  detail::keep_first_failure(rbd::filter_init(start, 0.06f, 40.0f, &f), &first);
  const rbd::FilterNoise noise{0.06f, 1e-6f, 1e-6f, rbd::kFilterGateChi2_3dof_999};
  const rbd::Mat3 half_turn{{{1.0f, 0.0f, 0.0f}, {0.0f, -1.0f, 0.0f}, {0.0f, 0.0f, -1.0f}}};
  BitHash h;
  for (std::uint32_t i = 2; i < kSeenFrames; ++i) {
    detail::keep_first_failure(rbd::filter_propagate(p.inertia, p.config, noise, &f), &first);
    if (i % 5u != 0u) {
      const rbd::Mat3 R = i == 13u ? rbd::matmul(p.seen[i], half_turn) : p.seen[i];
      rbd::FilterInnovation info{};
      detail::keep_first_failure(rbd::filter_update(R, noise, &f, &info), &first);
      h.add(info.a.x);
      h.add(info.a.y);
      h.add(info.a.z);
      h.add(info.mahalanobis2);
    }
    add_state(&h, f.estimate);
    for (int r = 0; r < rbd::kFilterStates; ++r) {
      for (int c = r; c < rbd::kFilterStates; ++c) {
        h.add(f.P[r][c]);
      }
    }
  }
  h.add(static_cast<float>(f.updates));
  h.add(static_cast<float>(f.rejected));
  return {h.value(), first};
}

// The attitude tracker (rbd/attitude_tracker.h) over the same attitudes,
// with its defaults: frames 0 .. 4 acquire it, frame 9 is missing (a gap in
// the history), frames 14 .. 17 are turned half a turn (gated out, then the
// fit of the frames kept, through the gap, acquires the body again); hashes
// the estimate and the covariance after every frame, and the counters.
inline Outcome attitude_tracker_hash(Workspace& ws) noexcept {
  rbd::Status first = rbd::Status::kOk;
  seen_prism(ws, &first);
  const SeenPrism& p = ws.prism;
  const rbd::TrackerConfig config = rbd::default_tracker_config();
  rbd::AttitudeTracker t{};
  detail::keep_first_failure(rbd::tracker_init(config, &t), &first);
  const rbd::Mat3 half_turn{{{1.0f, 0.0f, 0.0f}, {0.0f, -1.0f, 0.0f}, {0.0f, 0.0f, -1.0f}}};
  BitHash h;
  for (std::uint32_t i = 0; i < kSeenFrames; ++i) {
    if (i == 9u) {
      detail::keep_first_failure(rbd::tracker_miss(p.inertia, p.config, config, &t), &first);
    } else {
      const rbd::Mat3 R = i >= 14u && i < 18u ? rbd::matmul(p.seen[i], half_turn) : p.seen[i];
      detail::keep_first_failure(rbd::tracker_measure(R, p.inertia, p.config, config, &t, nullptr), &first);
    }
    if (!t.acquired) continue;
    add_state(&h, t.filter.estimate);
    for (int r = 0; r < rbd::kFilterStates; ++r) {
      for (int c = r; c < rbd::kFilterStates; ++c) {
        h.add(t.filter.P[r][c]);
      }
    }
  }
  h.add(static_cast<float>(t.acquisitions));
  h.add(static_cast<float>(t.gated));
  h.add(static_cast<float>(t.history_count));
  h.add(static_cast<float>(t.frame));
  h.add(static_cast<float>(t.lost));
  return {h.value(), first};
}

// One golden check: what was expected and what this target computed.
struct Check {
  const char* name;
  std::uint64_t expected;
  Outcome got;
  bool passed() const noexcept { return got.status == rbd::Status::kOk && got.hash == expected; }
};

inline constexpr int kRuntimeCheckCount = 6;

// Runs the runtime's golden checks into checks[]; returns how many failed.
inline int run_runtime_checks(Workspace& ws, Check (&checks)[kRuntimeCheckCount]) noexcept {
  checks[0] = {"rollout", kRolloutHash, rollout_hash(ws)};
  checks[1] = {"so3", kSo3Hash, so3_hash()};
  checks[2] = {"detmath", kDetmathHash, detmath_hash()};
  checks[3] = {"state_fit", kStateFitHash, state_fit_hash(ws)};
  checks[4] = {"attitude_filter", kAttitudeFilterHash, attitude_filter_hash(ws)};
  checks[5] = {"attitude_tracker", kAttitudeTrackerHash, attitude_tracker_hash(ws)};
  int failed = 0;
  for (const Check& c : checks) {
    failed += c.passed() ? 0 : 1;
  }
  return failed;
}

}  // namespace rbd_golden
