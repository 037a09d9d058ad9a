// Frames of a dataset for the exporter's calibration and reports.
#pragma once

#include <cstdint>
#include <optional>
#include <utility>
#include <string>
#include <vector>

#include "dataset.h"
#include "range_search.h"

namespace rbd::exporter {

// "fnv1a64:<16 hex digits>" of a dataset folder's files (the provenance's
// dataset_hash).
std::string dataset_fnv1a(const std::string& dir);

// n calibration frames (H x W x C uint8 each), spread evenly over the
// training trajectories and their times: frame i is trajectory
// train[i mod |train|] at time 7 i mod frames.
std::vector<std::vector<std::uint8_t>> calibration_frames(const rbd::trainer::Dataset& data,
                                                          const rbd::trainer::Split& split, int n);

// The angle (degrees) between the attitudes two model files encode, on
// every `step`-th frame of the given trajectories where both encode.
std::vector<double> latent_difference_deg(RuntimeModel& a, RuntimeModel& b, const rbd::trainer::Dataset& data,
                                          const std::vector<std::int64_t>& trajectories, std::int64_t step = 5);

// Mean pixel MSE of frames 2 .. horizon + 1 predicted by the runtime from
// frames 0 and 1 of trajectory k; none if the runtime refuses the pair (a
// degenerate encoding, or a rate beyond the integrator's step:
// kRateOutOfRange) or the rollout.
std::optional<double> runtime_rollout_mse(RuntimeModel& rt, const rbd::trainer::Dataset& data, std::int64_t k,
                                          std::int64_t horizon);

// Mean and population standard deviation (0, 0 for none).
std::pair<double, double> mean_std(const std::vector<double>& v);

}  // namespace rbd::exporter
