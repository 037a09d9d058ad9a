#include "rbd/attitude_tracker.h"

#include "rbd/state_fit.h"

namespace rbd {
namespace {

constexpr float kDegToRad = 0.017453292f;

void drop_oldest(AttitudeTracker* t) noexcept {
  for (std::uint32_t i = 1; i < t->history_count; ++i) {
    t->history[i - 1] = t->history[i];
    t->history_frame[i - 1] = t->history_frame[i];
  }
  --t->history_count;
}

// Frame numbers relative to the oldest one kept, so that they stay small
// however long the tracker runs.
void rebase(AttitudeTracker* t) noexcept {
  const std::uint32_t base = t->history_count > 0u ? t->history_frame[0] : t->frame;
  for (std::uint32_t i = 0; i < t->history_count; ++i) {
    t->history_frame[i] = t->history_frame[i] - base;
  }
  t->frame = t->frame - base;
}

// The current frame's attitude into the history, which keeps at most
// kTrackerHistory frames within the last kTrackerSpan.
void push(AttitudeTracker* t, const Mat3& R) noexcept {
  while (t->history_count > 0u &&
         (t->history_count == kTrackerHistory || t->frame - t->history_frame[0] >= kTrackerSpan)) {
    drop_oldest(t);
  }
  t->history[t->history_count] = R;
  t->history_frame[t->history_count] = t->frame;
  ++t->history_count;
}

// The end of a frame, measured or missing.
void next_frame(AttitudeTracker* t) noexcept {
  ++t->frame;
  if (t->history_count > 0u && t->frame - t->history_frame[0] >= kTrackerSpan) {
    drop_oldest(t);  // at most one frame leaves the span per frame
  }
  rebase(t);
}

// A propagation that failed with the body's rate beyond RK4's step or a
// covariance no longer finite: the body is lost, to be acquired again.
bool lost_body(Status st) noexcept { return st == Status::kRateOutOfRange || st == Status::kNotFinite; }

// The filter started at the batch fit of the tracker's history, with the
// covariance of a straight-line fit to those frames (header). Fails, leaving
// *out alone, where the fit fails or its rate is beyond RK4's step.
Status acquire(const AttitudeTracker& t, const Inertia& inertia, const IntegratorConfig& integrator,
               const TrackerConfig& config, AttitudeFilter* out) noexcept {
  StateFit fit{};
  Status st = fit_state_frames(t.history, t.history_frame, t.history_count, inertia, integrator, &fit);
  if (ok(st)) {
    st = check_step_rotation(fit.last.pi_body, inertia.J_inv, integrator.dt / static_cast<float>(integrator.substeps));
  }
  AttitudeFilter f{};
  const float sigma = config.noise.measurement_sigma;
  if (ok(st)) {
    st = filter_init(fit.last, sigma, sigma, &f);
  }
  if (!ok(st)) {
    return st;
  }
  const float k = static_cast<float>(t.history_count);
  const float s2 = sigma * sigma;
  const float dt = integrator.dt;
  const float var_a = s2 * (1.0f / k + 3.0f * (k - 1.0f) / (k * (k + 1.0f)));
  const float var_w = s2 * 12.0f / (k * (k * k - 1.0f)) / (dt * dt);
  const float cov_aw = s2 * 6.0f / (k * (k + 1.0f)) / dt;
  const Mat3& J = inertia.J;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      const float jj = (J.m[i][0] * J.m[j][0] + J.m[i][1] * J.m[j][1]) + J.m[i][2] * J.m[j][2];  // (J J^T)_ij
      f.P[i][j] = i == j ? var_a : 0.0f;
      f.P[i][3 + j] = cov_aw * J.m[j][i];  // Cov(a, Pi) = Cov(a, w) J^T
      f.P[3 + i][j] = cov_aw * J.m[i][j];
      f.P[3 + i][3 + j] = var_w * jj;
    }
  }
  *out = f;
  return Status::kOk;
}

bool config_ok(const TrackerConfig& c) noexcept {
  return c.acquire_frames >= 3u && c.acquire_frames <= kTrackerHistory && c.reacquire_after >= 1u;
}

}  // namespace

TrackerConfig default_tracker_config() noexcept {
  TrackerConfig c{};
  c.noise = FilterNoise{4.0f * kDegToRad, 1e-6f, 1e-6f, kFilterGateChi2_3dof_999};
  c.acquire_frames = 5;
  c.reacquire_after = 3;
  return c;
}

TrackerConfig tracker_config_with_sigma(float measurement_sigma) noexcept {
  TrackerConfig c = default_tracker_config();
  if (measurement_sigma > 0.0f) {
    c.noise.measurement_sigma = measurement_sigma;
  }
  return c;
}

Status tracker_init(const TrackerConfig& config, AttitudeTracker* tracker) noexcept {
  if (tracker == nullptr || !config_ok(config)) {
    return Status::kInvalidArgument;
  }
  const Status st = check_filter_noise(config.noise);
  if (!ok(st)) {
    return st;
  }
  *tracker = AttitudeTracker{};
  return Status::kOk;
}

namespace {

// Before acquisition (or after the body is lost): the frame joins the
// history, whose fit acquires the body once it holds acquire_frames.
void measure_unacquired(const Mat3& R, const Inertia& inertia, const IntegratorConfig& integrator,
                        const TrackerConfig& config, AttitudeTracker* tracker) noexcept {
  push(tracker, R);
  AttitudeFilter f{};
  if (tracker->history_count >= config.acquire_frames && ok(acquire(*tracker, inertia, integrator, config, &f))) {
    tracker->filter = f;
    tracker->acquired = true;
    tracker->gated_in_a_row = 0;
    ++tracker->acquisitions;
  }
}

// After reacquire_after measurements in a row gated out: the fit of the
// history replaces the filter where it succeeds.
void reacquire(const Inertia& inertia, const IntegratorConfig& integrator, const TrackerConfig& config,
               AttitudeTracker* tracker) noexcept {
  AttitudeFilter again{};
  if (ok(acquire(*tracker, inertia, integrator, config, &again))) {
    // The counters carry on; the new filter's own ones start at zero.
    again.updates = tracker->filter.updates;
    again.rejected = tracker->filter.rejected;
    tracker->filter = again;
    tracker->gated_in_a_row = 0;
    ++tracker->acquisitions;
  }
}

}  // namespace

Status tracker_measure(const Mat3& inertial_R_body, const Inertia& inertia, const IntegratorConfig& integrator,
                       const TrackerConfig& config, AttitudeTracker* tracker, FilterInnovation* innovation) noexcept {
  if (tracker == nullptr || !config_ok(config)) {
    return Status::kInvalidArgument;
  }
  if (!all_finite(inertial_R_body)) {
    return Status::kNotFinite;
  }
  FilterInnovation info{};
  AttitudeFilter f = tracker->filter;
  Status st = tracker->acquired ? filter_propagate(inertia, integrator, config.noise, &f) : Status::kOk;
  if (tracker->acquired && lost_body(st)) {
    tracker->acquired = false;
    ++tracker->lost;
    st = Status::kOk;
  }
  if (!tracker->acquired) {
    measure_unacquired(inertial_R_body, inertia, integrator, config, tracker);
    next_frame(tracker);
    if (innovation != nullptr) {
      *innovation = info;
    }
    return Status::kOk;
  }
  if (ok(st)) {
    st = filter_update(inertial_R_body, config.noise, &f, &info);
  }
  if (!ok(st)) {
    return st;
  }
  tracker->filter = f;
  push(tracker, inertial_R_body);
  tracker->gated_in_a_row = info.accepted ? 0u : tracker->gated_in_a_row + 1u;
  tracker->gated += info.accepted ? 0u : 1u;
  if (tracker->gated_in_a_row >= config.reacquire_after && tracker->history_count >= config.acquire_frames) {
    reacquire(inertia, integrator, config, tracker);
  }
  next_frame(tracker);
  if (innovation != nullptr) {
    *innovation = info;
  }
  return Status::kOk;
}

Status tracker_miss(const Inertia& inertia, const IntegratorConfig& integrator, const TrackerConfig& config,
                    AttitudeTracker* tracker) noexcept {
  if (tracker == nullptr || !config_ok(config)) {
    return Status::kInvalidArgument;
  }
  if (tracker->acquired) {
    AttitudeFilter f = tracker->filter;
    const Status st = filter_propagate(inertia, integrator, config.noise, &f);
    if (lost_body(st)) {
      tracker->acquired = false;
      ++tracker->lost;
    } else if (!ok(st)) {
      return st;
    } else {
      tracker->filter = f;
    }
  }
  next_frame(tracker);
  return Status::kOk;
}

}  // namespace rbd
