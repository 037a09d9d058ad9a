// rbd-bench-rss MODEL FRAME0 FRAME1: runs only the flight runtime's path
// (load, estimate_state, 30-step rollout, 30 decodes when the model has a
// decoder) and prints the process's peak resident memory. A separate
// executable without LibTorch, so that nothing else is resident; rbd-bench
// forks and executes it.
#include <cstdio>
#include <exception>

#include "rbd/so3.h"
#include "runtime_path.h"

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: rbd-bench-rss MODEL FRAME0 FRAME1\n");
    return 2;
  }
  try {
    const long start_kb = rbd::bench::proc_status_kb("VmHWM");
    const std::string f0 = rbd::bench::read_file(argv[2]), f1 = rbd::bench::read_file(argv[3]);
    rbd::bench::RuntimeModel rt(rbd::bench::read_file(argv[1]));
    if (!rt.error.empty() || f0.size() != f1.size()) {
      std::fprintf(stderr, "rbd-bench-rss: %s\n", rt.error.empty() ? "frame sizes differ" : rt.error.c_str());
      return 1;
    }
    const auto* p0 = reinterpret_cast<const std::uint8_t*>(f0.data());
    const auto* p1 = reinterpret_cast<const std::uint8_t*>(f1.data());
    rbd::RigidBodyState out[rbd::bench::kRolloutSteps];
    for (int rep = 0; rep < 10; ++rep) {
      if (!rbd::bench::full_path(rt, p0, p1, f0.size(), out)) return 1;
      if (rt.model.has_decoder) {
        std::string img(f0.size(), '\0');
        for (const rbd::RigidBodyState& s : out) {
          if (rt.predictor.decode(rbd::quat_to_matrix(s.inertial_q_body), reinterpret_cast<std::uint8_t*>(img.data()),
                                  img.size()) != rbd::Status::kOk) {
            return 1;
          }
        }
      }
    }
    std::printf("vmhwm_kb=%ld start_vmhwm_kb=%ld model_bytes=%zu arena_bytes=%zu\n", rbd::bench::proc_status_kb("VmHWM"),
                start_kb, rt.bytes, rbd::required_arena_bytes(rt.model));
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-bench-rss: %s\n", e.what());
    return 1;
  }
}
