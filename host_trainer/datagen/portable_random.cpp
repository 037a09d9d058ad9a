#include "portable_random.h"

#include <cmath>
#include <stdexcept>

namespace rbd::datagen {
namespace {
// Rejection loops stop after this many draws; with acceptance >= 0.3 the
// chance of reaching it is below 1e-150.
constexpr int kMaxRejections = 1000;
// Points this close to the origin are rejected too: their direction would
// be dominated by the 2^-53 quantisation of the variates.
constexpr double kMinNormSquared = 1e-6;
}  // namespace

double PortableRandom::uniform01() {
  return static_cast<double>(engine_() >> 11) * (1.0 / 9007199254740992.0);  // 2^-53
}

Eigen::Vector3d PortableRandom::unit_vector() {
  for (int i = 0; i < kMaxRejections; ++i) {
    const double x = uniform_symmetric();
    const double y = uniform_symmetric();
    const double z = uniform_symmetric();
    const double n2 = (x * x + y * y) + z * z;
    if (n2 <= 1.0 && n2 >= kMinNormSquared) {
      const double inv = 1.0 / std::sqrt(n2);
      return {x * inv, y * inv, z * inv};
    }
  }
  throw std::runtime_error("PortableRandom::unit_vector: rejection sampling did not terminate");
}

Eigen::Quaterniond PortableRandom::rotation() {
  for (int i = 0; i < kMaxRejections; ++i) {
    const double w = uniform_symmetric();
    const double x = uniform_symmetric();
    const double y = uniform_symmetric();
    const double z = uniform_symmetric();
    const double n2 = ((w * w + x * x) + y * y) + z * z;
    if (n2 <= 1.0 && n2 >= kMinNormSquared) {
      const double s = (w < 0.0 ? -1.0 : 1.0) / std::sqrt(n2);
      return Eigen::Quaterniond(w * s, x * s, y * s, z * s);
    }
  }
  throw std::runtime_error("PortableRandom::rotation: rejection sampling did not terminate");
}

}  // namespace rbd::datagen
