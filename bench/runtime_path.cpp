#include "runtime_path.h"

#include <cstdio>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace rbd::bench {

RuntimeModel::RuntimeModel(const std::string& file_bytes) : words((file_bytes.size() + 3) / 4), bytes(file_bytes.size()) {
  std::memcpy(words.data(), file_bytes.data(), file_bytes.size());
  rbd::ModelCheck why{};
  if (rbd::load_model(reinterpret_cast<const std::uint8_t*>(words.data()), bytes, &model, &why) != rbd::Status::kOk) {
    error = std::string("model does not verify: ") + why.reason;
    return;
  }
  arena.resize(rbd::required_arena_bytes(model) / 4 + 1);
  if (predictor.init(model, arena.data(), arena.size() * 4) != rbd::Status::kOk) error = "predictor init failed";
}

std::string read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot read");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

bool full_path(RuntimeModel& rt, const std::uint8_t* f0, const std::uint8_t* f1, std::size_t image_bytes,
               rbd::RigidBodyState out[kRolloutSteps]) {
  rbd::EstimatedState s{};
  if (rt.predictor.estimate_state(f0, f1, image_bytes, &s) != rbd::Status::kOk) return false;
  return rt.predictor.rollout(s.state(), kRolloutSteps, out, kRolloutSteps) == rbd::Status::kOk;
}

long proc_status_kb(const char* field) {
  std::FILE* f = std::fopen("/proc/self/status", "r");
  if (f == nullptr) return -1;
  char line[256];
  long kb = -1;
  const std::size_t n = std::strlen(field);
  while (std::fgets(line, sizeof line, f) != nullptr) {
    if (std::strncmp(line, field, n) == 0 && line[n] == ':') {
      kb = std::strtol(line + n + 1, nullptr, 10);
      break;
    }
  }
  std::fclose(f);
  return kb;
}

}  // namespace rbd::bench
