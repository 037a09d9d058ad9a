#include "relabel.h"

#include <cmath>
#include <stdexcept>

#include "rbd/so3.h"
#include "rbd/state_fit.h"

namespace rbd::tools {

std::vector<std::uint32_t> window_starts(std::uint32_t frames, std::uint32_t window, std::uint32_t hop) {
  if (window < 1 || window > frames || hop < 1) throw std::invalid_argument("window_starts: need 1 <= window <= frames, hop >= 1");
  std::vector<std::uint32_t> starts;
  for (std::uint32_t s = 0; s + window < frames; s += hop) starts.push_back(s);
  starts.push_back(frames - window);
  return starts;
}

std::uint32_t fit_trajectory_attitudes(const Mat3* encoded, std::uint32_t frames, std::uint32_t window,
                                       std::uint32_t hop, const Inertia& inertia, const IntegratorConfig& config,
                                       Mat3* fitted) {
  std::uint32_t failed = 0;
  std::vector<double> distance(frames, INFINITY);  // from each frame to the centre of the window it took
  std::vector<RigidBodyState> path(window);
  for (std::uint32_t t = 0; t < frames; ++t) fitted[t] = encoded[t];
  for (std::uint32_t s : window_starts(frames, window, hop)) {
    StateFit fit{};
    if (!ok(fit_state(encoded + s, window, inertia, config, &fit)) ||
        !ok(rollout(fit.first, inertia, config, window - 1, path.data() + 1, window - 1))) {
      ++failed;
      continue;
    }
    path[0] = fit.first;
    const double centre = s + 0.5 * (window - 1);
    for (std::uint32_t i = 0; i < window; ++i) {
      const double d = std::fabs(static_cast<double>(s + i) - centre);
      if (d < distance[s + i]) {
        distance[s + i] = d;
        fitted[s + i] = quat_to_matrix(path[i].inertial_q_body);
      }
    }
  }
  return failed;
}

}  // namespace rbd::tools
