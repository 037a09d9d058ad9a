// The core of rbd-relabel (relabel_main.cpp): fitted trajectories through a
// trajectory's encoded attitudes, one attitude per frame.
#pragma once

#include <cstdint>
#include <vector>

#include "rbd/dynamics.h"
#include "rbd/linalg.h"

namespace rbd::tools {

// The first frames of the windows of `window` frames in a trajectory of
// `frames` >= window: 0, hop, 2 hop, ... below frames - window, then
// frames - window, so that every frame is inside a window.
std::vector<std::uint32_t> window_starts(std::uint32_t frames, std::uint32_t window, std::uint32_t hop);

// Fits a torque-free trajectory under `inertia` (fit_state, rbd/state_fit.h)
// to each window of encoded[0 .. frames-1] and writes to fitted[t] the
// attitude at frame t of the fitted trajectory whose window is centred
// nearest to t (the earlier window on a tie). A frame whose windows all fail
// keeps its encoding. Returns the number of windows whose fit or rollout
// failed.
std::uint32_t fit_trajectory_attitudes(const Mat3* encoded, std::uint32_t frames, std::uint32_t window,
                                       std::uint32_t hop, const Inertia& inertia, const IntegratorConfig& config,
                                       Mat3* fitted);

}  // namespace rbd::tools
