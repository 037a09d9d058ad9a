// Shared checks of the fuzz harnesses (tests/fuzz): a failed property
// prints what failed and aborts, which libFuzzer reports as a crash and
// saves the input.
#pragma once

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "rbd/predictor.h"
#include "rbd/status.h"

#define RBD_FUZZ_CHECK(cond, what)                                                \
  do {                                                                            \
    if (!(cond)) {                                                                \
      std::fprintf(stderr, "%s:%d: property failed: %s (%s)\n", __FILE__, __LINE__, \
                   what, #cond);                                                  \
      std::abort();                                                               \
    }                                                                             \
  } while (0)

namespace rbd_fuzz {

inline bool finite(float x) { return std::isfinite(x); }

inline bool finite(const rbd::Mat3& m) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      if (!finite(m.m[r][c])) {
        return false;
      }
    }
  }
  return true;
}

inline bool finite(const rbd::Vec3& v) { return finite(v.x) && finite(v.y) && finite(v.z); }

inline bool finite(const rbd::Quat& q) { return finite(q.w) && finite(q.x) && finite(q.y) && finite(q.z); }

inline bool finite(const rbd::RigidBodyState& s) { return finite(s.inertial_q_body) && finite(s.pi_body); }

// max |R^T R - I| <= tol.
inline bool orthonormal(const rbd::Mat3& R, double tol) {
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      double d = 0.0;
      for (int k = 0; k < 3; ++k) {
        d += static_cast<double>(R.m[k][i]) * static_cast<double>(R.m[k][j]);
      }
      if (std::fabs(d - (i == j ? 1.0 : 0.0)) > tol) {
        return false;
      }
    }
  }
  return true;
}

inline bool unit(const rbd::Quat& q, double tol) {
  const double n2 = static_cast<double>(q.w) * q.w + static_cast<double>(q.x) * q.x +
                    static_cast<double>(q.y) * q.y + static_cast<double>(q.z) * q.z;
  return std::fabs(std::sqrt(n2) - 1.0) <= tol;
}

// Properties of a successful estimate_state: every output finite, R a
// rotation, q a unit quaternion with w >= 0.
inline void check_estimate(const rbd::EstimatedState& s) {
  RBD_FUZZ_CHECK(finite(s.inertial_R_body), "estimate_state kOk with a non-finite R");
  RBD_FUZZ_CHECK(finite(s.inertial_q_body), "estimate_state kOk with a non-finite q");
  RBD_FUZZ_CHECK(finite(s.omega_body), "estimate_state kOk with a non-finite omega");
  RBD_FUZZ_CHECK(finite(s.pi_body), "estimate_state kOk with a non-finite pi");
  if (!orthonormal(s.inertial_R_body, 1e-4)) {
    const rbd::Mat3& R = s.inertial_R_body;
    std::fprintf(stderr, "R = [%a %a %a; %a %a %a; %a %a %a]\n", R.m[0][0], R.m[0][1], R.m[0][2], R.m[1][0],
                 R.m[1][1], R.m[1][2], R.m[2][0], R.m[2][1], R.m[2][2]);
  }
  RBD_FUZZ_CHECK(orthonormal(s.inertial_R_body, 1e-4), "estimate_state kOk with R not orthonormal");
  RBD_FUZZ_CHECK(unit(s.inertial_q_body, 1e-4), "estimate_state kOk with |q| != 1");
  RBD_FUZZ_CHECK(s.inertial_q_body.w >= 0.0f, "estimate_state kOk with q.w < 0");
}

inline void check_rollout(const rbd::RigidBodyState* out, unsigned n) {
  for (unsigned i = 0; i < n; ++i) {
    RBD_FUZZ_CHECK(finite(out[i]), "rollout kOk with a non-finite state");
    RBD_FUZZ_CHECK(unit(out[i].inertial_q_body, 1e-4), "rollout kOk with |q| != 1");
  }
}

}  // namespace rbd_fuzz
