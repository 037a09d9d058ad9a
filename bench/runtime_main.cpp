// rbd-bench-runtime: the flight runtime alone, without LibTorch (so that
// nothing else is resident, and so that it runs under valgrind: a library
// that rbd-bench loads stops valgrind in its initialiser).
//
//   rbd-bench-runtime --peak-rss MODEL FRAME0 FRAME1
//       load, then 10 x (estimate_state, 30-step rollout, 30 decodes when the
//       model has a decoder); prints the process's peak resident memory.
//       rbd-bench forks and executes it.
//   rbd-bench-runtime --callgrind-once encode-int8|encode|rollout30 [--model FILE]
//       loads the model (default models/prism.int8.rbdm) and the prism
//       golden frames, then runs exactly one operation between
//       CALLGRIND_START/STOP_INSTRUMENTATION:
//         valgrind --tool=callgrind --instr-atstart=no --collect-atstart=no
//                  build/host-release/bin/rbd-bench-runtime --callgrind-once encode-int8
#include <valgrind/callgrind.h>

#include <cstdio>
#include <cstring>
#include <exception>
#include <string>

#include "rbd/so3.h"
#include "runtime_path.h"

namespace {

constexpr std::size_t kImageBytes = 28 * 28 * 3;
const std::string kSource = RBD_SOURCE_DIR;

int peak_rss(const char* model, const char* frame0, const char* frame1) {
  const long start_kb = rbd::bench::proc_status_kb("VmHWM");
  const std::string f0 = rbd::bench::read_file(frame0), f1 = rbd::bench::read_file(frame1);
  rbd::bench::RuntimeModel rt(rbd::bench::read_file(model));
  if (!rt.error.empty() || f0.size() != f1.size()) {
    std::fprintf(stderr, "rbd-bench-runtime: %s\n", rt.error.empty() ? "frame sizes differ" : rt.error.c_str());
    return 1;
  }
  const auto* p0 = reinterpret_cast<const std::uint8_t*>(f0.data());
  const auto* p1 = reinterpret_cast<const std::uint8_t*>(f1.data());
  rbd::RigidBodyState out[rbd::bench::kRolloutSteps];
  std::string img(f0.size(), '\0');
  for (int rep = 0; rep < 10; ++rep) {
    if (!rbd::bench::full_path(rt, p0, p1, f0.size(), out)) return 1;
    if (!rt.model.has_decoder) continue;
    for (const rbd::RigidBodyState& s : out) {
      if (rt.predictor.decode(rbd::quat_to_matrix(s.inertial_q_body), reinterpret_cast<std::uint8_t*>(img.data()),
                              img.size()) != rbd::Status::kOk) {
        return 1;
      }
    }
  }
  std::printf("vmhwm_kb=%ld start_vmhwm_kb=%ld model_bytes=%zu arena_bytes=%zu\n", rbd::bench::proc_status_kb("VmHWM"),
              start_kb, rt.bytes, rbd::required_arena_bytes(rt.model));
  return 0;
}

int callgrind_once(const std::string& what, const std::string& model_path) {
  rbd::bench::RuntimeModel rt(rbd::bench::read_file(model_path));
  if (!rt.error.empty()) {
    std::fprintf(stderr, "%s: %s\n", model_path.c_str(), rt.error.c_str());
    return 1;
  }
  const std::string f0 = rbd::bench::read_file(kSource + "/tests/golden/frames/prism_frame0.rgb");
  const std::string f1 = rbd::bench::read_file(kSource + "/tests/golden/frames/prism_frame1.rgb");
  if (f0.size() != kImageBytes || f1.size() != kImageBytes) return 1;
  const auto* p0 = reinterpret_cast<const std::uint8_t*>(f0.data());
  const auto* p1 = reinterpret_cast<const std::uint8_t*>(f1.data());
  rbd::EstimatedState s{};
  if (rt.predictor.estimate_state(p0, p1, kImageBytes, &s) != rbd::Status::kOk) return 1;
  rbd::Mat3 R{};
  rbd::RigidBodyState out[rbd::bench::kRolloutSteps]{};
  rbd::Status st = rbd::Status::kOk;
  if (what == "encode-int8" || what == "encode") {
    if (what == "encode-int8" && rt.model.number_type != rbd::NumberType::kInt8) {
      std::fprintf(stderr, "%s is not an int8 model (use --callgrind-once encode)\n", model_path.c_str());
      return 2;
    }
    CALLGRIND_START_INSTRUMENTATION;
    CALLGRIND_TOGGLE_COLLECT;
    st = rt.predictor.encode(p0, kImageBytes, &R);
    CALLGRIND_TOGGLE_COLLECT;
    CALLGRIND_STOP_INSTRUMENTATION;
  } else if (what == "rollout30") {
    CALLGRIND_START_INSTRUMENTATION;
    CALLGRIND_TOGGLE_COLLECT;
    st = rt.predictor.rollout(s.state(), rbd::bench::kRolloutSteps, out, rbd::bench::kRolloutSteps);
    CALLGRIND_TOGGLE_COLLECT;
    CALLGRIND_STOP_INSTRUMENTATION;
  } else {
    std::fprintf(stderr, "--callgrind-once: encode-int8, encode or rollout30\n");
    return 2;
  }
  std::printf("%s on %s: %s (R[0][0] = %.9g, q(t+30).w = %.9g)\n", what.c_str(), model_path.c_str(),
              rbd::status_name(st), static_cast<double>(R.m[0][0]),
              static_cast<double>(out[rbd::bench::kRolloutSteps - 1].inertial_q_body.w));
  return st == rbd::Status::kOk ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    if (argc == 5 && std::strcmp(argv[1], "--peak-rss") == 0) return peak_rss(argv[2], argv[3], argv[4]);
    if ((argc == 3 || argc == 5) && std::strcmp(argv[1], "--callgrind-once") == 0) {
      std::string model = kSource + "/models/prism.int8.rbdm";
      if (argc == 5) {
        if (std::strcmp(argv[3], "--model") != 0) return 2;
        model = argv[4];
      }
      return callgrind_once(argv[2], model);
    }
    std::fprintf(stderr,
                 "usage: rbd-bench-runtime --peak-rss MODEL FRAME0 FRAME1\n"
                 "       rbd-bench-runtime --callgrind-once encode-int8|encode|rollout30 [--model FILE]\n");
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-bench-runtime: %s\n", e.what());
    return 1;
  }
}
