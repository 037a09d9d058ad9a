#include "rbd/rbd.h"

#include <new>

#include "rbd/limits.h"
#include "rbd/predictor.h"

namespace {

static_assert(sizeof(rbd::Model) <= sizeof(rbd_model), "rbd_model storage too small");
static_assert(alignof(rbd::Model) <= alignof(rbd_model), "rbd_model storage under-aligned");
static_assert(sizeof(rbd::Predictor) <= sizeof(rbd_predictor), "rbd_predictor storage too small");
static_assert(alignof(rbd::Predictor) <= alignof(rbd_predictor), "rbd_predictor storage under-aligned");
static_assert(sizeof(rbd::AttitudeTracker) <= sizeof(rbd_tracker), "rbd_tracker storage too small");
static_assert(alignof(rbd::AttitudeTracker) <= alignof(rbd_tracker), "rbd_tracker storage under-aligned");

// The objects live in the C structs' opaque storage (placement new below).
const rbd::Model* as_model(const rbd_model* m) {
  return std::launder(static_cast<const rbd::Model*>(static_cast<const void*>(m->opaque)));
}
rbd::Predictor* as_predictor(rbd_predictor* p) {
  return std::launder(static_cast<rbd::Predictor*>(static_cast<void*>(p->opaque)));
}
const rbd::Predictor* as_predictor(const rbd_predictor* p) {
  return std::launder(static_cast<const rbd::Predictor*>(static_cast<const void*>(p->opaque)));
}

rbd::AttitudeTracker* as_tracker(rbd_tracker* t) {
  return std::launder(static_cast<rbd::AttitudeTracker*>(static_cast<void*>(t->opaque)));
}
const rbd::AttitudeTracker* as_tracker(const rbd_tracker* t) {
  return std::launder(static_cast<const rbd::AttitudeTracker*>(static_cast<const void*>(t->opaque)));
}

rbd_tracker_config to_c(const rbd::TrackerConfig& c) {
  return {c.noise.measurement_sigma, c.noise.process_attitude, c.noise.process_momentum, c.noise.gate,
          c.acquire_frames,          c.reacquire_after};
}

rbd::TrackerConfig from_c(const rbd_tracker_config& c) {
  return {{c.measurement_sigma, c.process_attitude, c.process_momentum, c.gate}, c.acquire_frames, c.reacquire_after};
}

rbd_status code(rbd::Status s) { return static_cast<rbd_status>(s); }

rbd::RigidBodyState from_c(const rbd_state& s) {
  return {{s.q[0], s.q[1], s.q[2], s.q[3]}, {s.pi[0], s.pi[1], s.pi[2]}};
}

rbd_state to_c(const rbd::RigidBodyState& s) {
  const rbd::Quat& q = s.inertial_q_body;
  return {{q.w, q.x, q.y, q.z}, {s.pi_body.x, s.pi_body.y, s.pi_body.z}};
}

void write_estimate(const rbd::EstimatedState& s, rbd_estimate* estimate) {
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      estimate->R[3 * r + c] = s.inertial_R_body.m[r][c];
    }
  }
  const rbd::Quat& q = s.inertial_q_body;
  const float qv[4] = {q.w, q.x, q.y, q.z};
  const float w[3] = {s.omega_body.x, s.omega_body.y, s.omega_body.z};
  const float pi[3] = {s.pi_body.x, s.pi_body.y, s.pi_body.z};
  for (int i = 0; i < 4; ++i) {
    estimate->q[i] = qv[i];
  }
  for (int i = 0; i < 3; ++i) {
    estimate->omega[i] = w[i];
    estimate->pi[i] = pi[i];
  }
}

}  // namespace

extern "C" {

rbd_status rbd_model_load(rbd_model* model, const uint8_t* bytes, size_t size) {
  if (model == nullptr) {
    return code(rbd::Status::kInvalidArgument);
  }
  // Placement new into caller storage, no heap: nothing is owned or freed.
  rbd::Model* m = new (model->opaque) rbd::Model{};  // NOLINT(cppcoreguidelines-owning-memory)
  return code(rbd::load_model(bytes, size, m));
}

size_t rbd_required_arena_bytes(const rbd_model* model) {
  return model == nullptr ? 0u : rbd::required_arena_bytes(*as_model(model));
}

rbd_status rbd_predictor_init(rbd_predictor* predictor, const rbd_model* model, void* arena, size_t arena_bytes) {
  if (predictor == nullptr || model == nullptr) {
    return code(rbd::Status::kInvalidArgument);
  }
  // Placement new into caller storage, no heap: nothing is owned or freed.
  // cppcheck-suppress legacyUninitvar ; cppcheck 2.10 misparses this placement new (p is initialised by it)
  rbd::Predictor* p = new (predictor->opaque) rbd::Predictor{};  // NOLINT(cppcoreguidelines-owning-memory)
  return code(p->init(*as_model(model), arena, arena_bytes));
}

rbd_status rbd_encode(rbd_predictor* predictor, const uint8_t* image, size_t image_bytes, float R[9]) {
  if (predictor == nullptr || R == nullptr) {
    return code(rbd::Status::kInvalidArgument);
  }
  rbd::Mat3 m{};
  const rbd::Status st = as_predictor(predictor)->encode(image, image_bytes, &m);
  if (!rbd::ok(st)) {
    return code(st);
  }
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      R[3 * r + c] = m.m[r][c];
    }
  }
  return code(rbd::Status::kOk);
}

rbd_status rbd_estimate_state_fitted(const rbd_predictor* predictor, const float* R, uint32_t n_frames,
                                     rbd_estimate* estimate) {
  if (predictor == nullptr || R == nullptr || estimate == nullptr || n_frames > RBD_C_MAX_FIT_FRAMES) {
    return code(rbd::Status::kInvalidArgument);
  }
  rbd::Mat3 frames[RBD_C_MAX_FIT_FRAMES];
  for (uint32_t i = 0; i < n_frames; ++i) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        frames[i].m[r][c] = R[9u * i + static_cast<uint32_t>(3 * r + c)];
      }
    }
  }
  rbd::EstimatedState s{};
  const rbd::Status st = as_predictor(predictor)->estimate_state_fitted(frames, n_frames, &s);
  if (!rbd::ok(st)) {
    return code(st);
  }
  write_estimate(s, estimate);
  return code(rbd::Status::kOk);
}

rbd_status rbd_estimate_state(rbd_predictor* predictor, const uint8_t* frame_t, const uint8_t* frame_t1,
                              size_t image_bytes, rbd_estimate* estimate) {
  if (predictor == nullptr || estimate == nullptr) {
    return code(rbd::Status::kInvalidArgument);
  }
  rbd::EstimatedState s{};
  const rbd::Status st = as_predictor(predictor)->estimate_state(frame_t, frame_t1, image_bytes, &s);
  if (!rbd::ok(st)) {
    return code(st);
  }
  write_estimate(s, estimate);
  return code(rbd::Status::kOk);
}
rbd_status rbd_rollout(const rbd_predictor* predictor, const rbd_state* initial, uint32_t n_steps, rbd_state* out,
                       uint32_t capacity) {
  if (predictor == nullptr || initial == nullptr || out == nullptr) {
    return code(rbd::Status::kInvalidArgument);
  }
  // The limit of the C++ API, which the chunks below would not reach.
  if (n_steps > rbd::kMaxRolloutSteps) {
    return code(rbd::Status::kInvalidArgument);
  }
  if (capacity < n_steps) {
    return code(rbd::Status::kBufferTooSmall);
  }
  // Rolled out in chunks through a small stack buffer: continuing a rollout
  // from its last state gives the same bits as one long call.
  constexpr uint32_t kChunk = 16;
  rbd::RigidBodyState chunk[kChunk];
  rbd::RigidBodyState state = from_c(*initial);
  uint32_t done = 0;
  if (n_steps == 0u) {
    return code(as_predictor(predictor)->rollout(state, 0u, chunk, kChunk));
  }
  while (done < n_steps) {
    const uint32_t n = (n_steps - done) < kChunk ? (n_steps - done) : kChunk;
    const rbd::Status st = as_predictor(predictor)->rollout(state, n, chunk, kChunk);
    if (!rbd::ok(st)) {
      return code(st);
    }
    // n >= 1 here (done < n_steps); cppcheck 2.10 loses that through the ternary.
    // cppcheck-suppress knownConditionTrueFalse
    for (uint32_t i = 0; i < n; ++i) {
      out[done + i] = to_c(chunk[i]);
    }
    // cppcheck-suppress negativeIndex ; n >= 1, as above
    state = chunk[n - 1u];
    done += n;
  }
  return code(rbd::Status::kOk);
}

rbd_status rbd_decode(rbd_predictor* predictor, const float R[9], uint8_t* image, size_t image_bytes) {
  if (predictor == nullptr || R == nullptr) {
    return code(rbd::Status::kInvalidArgument);
  }
  rbd::Mat3 m{};
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      m.m[r][c] = R[3 * r + c];
    }
  }
  return code(as_predictor(predictor)->decode(m, image, image_bytes));
}

const char* rbd_status_name(rbd_status status) {
  if (status < 0 || status > 255) {
    return "unknown_status";
  }
  return rbd::status_name(static_cast<rbd::Status>(status));
}

rbd_tracker_config rbd_tracker_default_config(void) { return to_c(rbd::default_tracker_config()); }

rbd_tracker_config rbd_tracker_model_config(const rbd_predictor* predictor) {
  return predictor == nullptr ? to_c(rbd::default_tracker_config()) : to_c(as_predictor(predictor)->tracker_config());
}

rbd_status rbd_filter_init(const rbd_predictor* predictor, const rbd_tracker_config* config, rbd_tracker* tracker) {
  if (predictor == nullptr || config == nullptr || tracker == nullptr) {
    return code(rbd::Status::kInvalidArgument);
  }
  // Placement new into caller storage, no heap: nothing is owned or freed.
  rbd::AttitudeTracker* t = new (tracker->opaque) rbd::AttitudeTracker{};  // NOLINT(cppcoreguidelines-owning-memory)
  return code(as_predictor(predictor)->filter_init(from_c(*config), t));
}

rbd_status rbd_filter_update(rbd_predictor* predictor, const rbd_tracker_config* config, rbd_tracker* tracker,
                             const uint8_t* frame, size_t image_bytes, int* accepted) {
  if (predictor == nullptr || config == nullptr || tracker == nullptr) {
    return code(rbd::Status::kInvalidArgument);
  }
  rbd::FilterInnovation info{};
  const rbd::Status st =
      as_predictor(predictor)->filter_update(frame, image_bytes, from_c(*config), as_tracker(tracker), &info);
  if (accepted != nullptr) {
    *accepted = rbd::ok(st) && info.accepted ? 1 : 0;
  }
  return code(st);
}

rbd_status rbd_filter_skip(const rbd_predictor* predictor, const rbd_tracker_config* config, rbd_tracker* tracker) {
  if (predictor == nullptr || config == nullptr || tracker == nullptr) {
    return code(rbd::Status::kInvalidArgument);
  }
  return code(as_predictor(predictor)->filter_skip(from_c(*config), as_tracker(tracker)));
}

rbd_status rbd_filter_state(const rbd_predictor* predictor, const rbd_tracker* tracker, rbd_estimate* estimate) {
  if (predictor == nullptr || tracker == nullptr || estimate == nullptr) {
    return code(rbd::Status::kInvalidArgument);
  }
  rbd::EstimatedState s{};
  const rbd::Status st = as_predictor(predictor)->filter_state(*as_tracker(tracker), &s);
  if (rbd::ok(st)) {
    write_estimate(s, estimate);
  }
  return code(st);
}

rbd_status rbd_filter_predict(const rbd_predictor* predictor, const rbd_tracker* tracker, uint32_t n_steps,
                              rbd_state* out, uint32_t capacity) {
  rbd_estimate e;
  const rbd_status st = rbd_filter_state(predictor, tracker, &e);
  if (st != 0) {
    return st;
  }
  const rbd_state start = {{e.q[0], e.q[1], e.q[2], e.q[3]}, {e.pi[0], e.pi[1], e.pi[2]}};
  return rbd_rollout(predictor, &start, n_steps, out, capacity);
}

}  // extern "C"
