// Tracking a body from encoded attitudes, frame by frame: the attitude
// filter (rbd/attitude_filter.h) with an acquisition by the batch state fit
// (rbd/state_fit.h) at the start and after the body is lost.
//
// - Acquisition: once acquire_frames consecutive frames are measured, the
//   batch fit of them (robust, several starts: a few confused faces do not
//   mislead it) gives the state at the last one, with the covariance of a
//   straight-line fit to K frames of errors sigma per axis: attitude
//   (1/K + 3 (K-1) / (K (K+1))) sigma^2, rotation per frame 12 / (K (K^2-1))
//   sigma^2, their covariance 6 / (K (K+1)) sigma^2, the momentum J times the
//   rate. A fit whose rate is beyond RK4's step waits for one more frame.
// - Tracking: each frame propagates the filter by one frame interval and
//   fuses the frame's attitude (gated); a missing frame propagates only.
// - Re-acquisition: after reacquire_after measurements in a row are gated
//   out, either the body is lost (its rate far off) or a stretch of faces is
//   confused; the batch fit of every consecutive frame kept (up to
//   kTrackerHistory, since the last missing one) tells the two apart, and
//   its state replaces the filter's where RK4 can follow its rate.
//
// E89 (docs/experiments.md): on the prism's encodings this predicts as well
// as the batch fit of the same frames, at one filter step per frame.
// Flight rules: no heap, bounded loops, statuses; the fit's memory is the
// tracker's own history (kTrackerHistory attitudes).
#pragma once

#include <cstdint>

#include "rbd/attitude_filter.h"
#include "rbd/dynamics.h"
#include "rbd/linalg.h"
#include "rbd/status.h"

namespace rbd {

// Consecutive measured attitudes the tracker keeps for the fit.
inline constexpr std::uint32_t kTrackerHistory = 32;

struct TrackerConfig {
  FilterNoise noise;
  std::uint32_t acquire_frames;   // frames of the first fit, 3 .. kTrackerHistory
  std::uint32_t reacquire_after;  // measurements gated out in a row before the fit again, >= 1
};

// The defaults of E89: sigma 4 degrees, process noise 1e-6, the chi-square
// 99.9 % gate, 5 frames to acquire, 3 gated out to acquire again.
TrackerConfig default_tracker_config() noexcept;

// default_tracker_config() with measurement_sigma, where it is > 0 (a model
// file's calibrated attitude noise, Model::measurement_sigma), in place of
// the default 4 degrees.
TrackerConfig tracker_config_with_sigma(float measurement_sigma) noexcept;

struct AttitudeTracker {
  AttitudeFilter filter;                // valid once acquired
  bool acquired;
  Mat3 history[kTrackerHistory];        // the last consecutive measured attitudes, oldest first
  std::uint32_t history_count;
  std::uint32_t gated_in_a_row;
  std::uint32_t acquisitions;           // fits that (re)started the filter
  std::uint32_t gated;                  // measurements gated out, all told
};

// kInvalidArgument for a null tracker or acquire_frames / reacquire_after
// out of range; check_filter_noise's status.
Status tracker_init(const TrackerConfig& config, AttitudeTracker* tracker) noexcept;

// One frame's encoded attitude. `innovation` (may be null) is the filter's,
// with accepted = false before the body is acquired. kInvalidArgument for a
// null tracker; kNotFinite for a non-finite attitude; the filter's statuses
// (the tracker is unchanged on an error). A fit that fails to acquire is no
// error: the tracker waits for more frames.
Status tracker_measure(const Mat3& inertial_R_body, const Inertia& inertia, const IntegratorConfig& integrator,
                       const TrackerConfig& config, AttitudeTracker* tracker, FilterInnovation* innovation) noexcept;

// One missing frame: the filter propagates (once acquired); the history of
// consecutive frames starts again.
Status tracker_miss(const Inertia& inertia, const IntegratorConfig& integrator, const TrackerConfig& config,
                    AttitudeTracker* tracker) noexcept;

}  // namespace rbd
