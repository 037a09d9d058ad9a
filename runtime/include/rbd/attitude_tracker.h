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
// - The history: the last measured attitudes (up to kTrackerHistory) with
//   their frame numbers, within the last kTrackerSpan frames; a missing
//   frame is a gap in it, and the fits run through gaps (fit_state_frames),
//   so the acquisition needs acquire_frames measured frames, not
//   consecutive ones.
// - Re-acquisition: after reacquire_after measurements in a row are gated
//   out, either the body is lost (its rate far off) or a stretch of faces is
//   confused; the batch fit of every frame in the history tells the two
//   apart, and its state replaces the filter's where RK4 can follow its rate.
// - Lost: where the filter cannot be propagated (its rate beyond RK4's step,
//   or a covariance no longer finite) the body is lost; the tracker acquires
//   it again from the history.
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

// Measured attitudes the tracker keeps for the fit, and the frames they may span.
inline constexpr std::uint32_t kTrackerHistory = 32;
inline constexpr std::uint32_t kTrackerSpan = 64;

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
  Mat3 history[kTrackerHistory];        // the last measured attitudes, oldest first
  std::uint32_t history_frame[kTrackerHistory];  // their frame numbers
  std::uint32_t history_count;
  std::uint32_t frame;                  // the next frame's number (measured or missing)
  std::uint32_t gated_in_a_row;
  std::uint32_t acquisitions;           // fits that (re)started the filter
  std::uint32_t gated;                  // measurements gated out, all told
  std::uint32_t lost;                   // propagations that failed: the body was lost
};

// kInvalidArgument for a null tracker or acquire_frames / reacquire_after
// out of range; check_filter_noise's status.
Status tracker_init(const TrackerConfig& config, AttitudeTracker* tracker) noexcept;

// One frame's encoded attitude. `innovation` (may be null) is the filter's,
// with accepted = false before the body is acquired. kInvalidArgument for a
// null tracker; kNotFinite for a non-finite attitude; filter_update's
// statuses (the tracker is unchanged on an error). A fit that fails to
// acquire is no error: the tracker waits for more frames; nor is a
// propagation that fails: the body is lost (++lost) and acquired again.
Status tracker_measure(const Mat3& inertial_R_body, const Inertia& inertia, const IntegratorConfig& integrator,
                       const TrackerConfig& config, AttitudeTracker* tracker, FilterInnovation* innovation) noexcept;

// One missing frame: the filter propagates (once acquired; a propagation
// that fails loses the body, as above); the history keeps its frames, with
// a gap.
Status tracker_miss(const Inertia& inertia, const IntegratorConfig& integrator, const TrackerConfig& config,
                    AttitudeTracker* tracker) noexcept;

}  // namespace rbd
