// J of a model file (.rbdm), read and verified by the flight runtime, for
// rbd-train --init-inertia-from: a run that learns in the latent frame of
// that model (rbd-relabel's chart) starts from the J that made it.
#pragma once

#include <array>
#include <string>

namespace rbd::trainer {

// J row-major as the file holds it (float32 widened); throws
// std::runtime_error with the path and the runtime's reason if the file
// cannot be read or does not verify.
std::array<double, 9> model_file_inertia(const std::string& path);

}  // namespace rbd::trainer
