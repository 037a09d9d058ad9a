#include "model_inertia.h"

#include <stdexcept>

#include "model_file.h"

namespace rbd::trainer {

std::array<double, 9> model_file_inertia(const std::string& path) {
  const rbd::tools::ModelFile file(path);
  if (file.status != rbd::Status::kOk) {
    throw std::runtime_error(path + ": not a valid model file (" + file.describe_failure() + ")");
  }
  std::array<double, 9> J{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) J[static_cast<std::size_t>(3 * r + c)] = file.model.inertia.J.m[r][c];
  return J;
}

}  // namespace rbd::trainer
