// rbd-bench: the flight runtime (int8 and float32) against LibTorch float32,
// batch 1, one thread, on the same weights, in one process.
//
// The weights: a LibTorch so3 SequenceModel made with a fixed seed, in eval
// mode, exported in memory to float32 and int8 runtime models with the
// exporter's functions (int8 calibrated on rendered prism frames). The shipped
// models/prism.{f32,int8}.rbdm are benchmarked in the runtime and, where
// XNNPACK was found at build time (RBD_HAVE_XNNPACK), as XNNPACK operator
// chains from the same files (xnnpack_networks.h: float32 and per-channel
// int8), after a layer-by-layer agreement check; the last tables give
// runtime time / XNNPACK time.
//
//   rbd-bench [--json FILE] [Google Benchmark flags, e.g. --benchmark_repetitions=5]
//   rbd-bench --callgrind-once encode-int8|encode|rollout30 [--model FILE]
//       executes rbd-bench-runtime with the same arguments: exactly one
//       runtime operation between CALLGRIND_START/STOP_INSTRUMENTATION. Under
//       valgrind run rbd-bench-runtime itself (runtime_main.cpp): rbd-bench
//       loads a library whose initialiser valgrind cannot execute.
#include <benchmark/benchmark.h>
#include <sys/wait.h>
#include <torch/torch.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "generate.h"
#include "int8_mac.h"
#include "memory.h"
#include "model_builder.h"
#include "models.h"
#include "rbd/network.h"
#include "rbd/so3.h"
#include "runtime_path.h"
#include "torch_networks.h"
#ifdef RBD_HAVE_XNNPACK
#include "xnnpack_networks.h"
#endif

namespace {

using rbd::bench::kRolloutSteps;
using rbd::bench::RuntimeModel;

constexpr std::size_t kImageBytes = 28 * 28 * 3;
constexpr std::uint32_t kMacLength = 4096;  // two 4 KiB vectors: in L1

const std::string kSource = RBD_SOURCE_DIR;

// ---------------------------------------------------------------------------
// Test material.
struct Frames {
  std::vector<std::uint8_t> f0, f1;
};

struct Seeded {
  std::shared_ptr<rbd::trainer::SequenceModel> torch_model;
  std::string f32, int8;
  Frames frames;                // frames 0 and 1 of a rendered prism trajectory
  torch::Tensor x0, x1;         // the same as (1, 3, 28, 28) float in [0,1]
};

torch::Tensor to_tensor(const std::vector<std::uint8_t>& frame) {
  return torch::from_blob(const_cast<std::uint8_t*>(frame.data()), {1, 28, 28, 3}, torch::kUInt8)
      .permute({0, 3, 1, 2})
      .to(torch::kFloat32)
      .div(255.0)
      .contiguous();
}

Seeded make_seeded() {
  Seeded s;
  torch::manual_seed(2024);
  s.torch_model = rbd::trainer::make_model(rbd::trainer::ModelKind::kSo3, 1e-3, 1);
  s.torch_model->eval();
  rbd::datagen::DatasetConfig cfg;
  cfg.body = "prism";
  cfg.n = 8;
  cfg.steps = 15;
  cfg.seed = 11;
  const rbd::datagen::Dataset data = rbd::datagen::generate(cfg);
  const std::size_t frames = data.images.size() / kImageBytes;
  std::vector<std::vector<std::uint8_t>> calib;
  for (std::size_t k = 0; k < frames; ++k) {
    calib.emplace_back(data.images.begin() + static_cast<std::ptrdiff_t>(k * kImageBytes),
                       data.images.begin() + static_cast<std::ptrdiff_t>((k + 1) * kImageBytes));
  }
  s.frames.f0 = calib[0];
  s.frames.f1 = calib[1];
  rbd::exporter::ModelSpec spec;
  {
    torch::NoGradGuard no_grad;
    spec.encoder = rbd::exporter::torch_encoder_network(*s.torch_model);
    spec.decoder = rbd::exporter::torch_decoder_network(*s.torch_model);
    const torch::Tensor J = s.torch_model->inertia().to(torch::kFloat64).contiguous();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) spec.J(r, c) = J[r][c].item<double>();
  }
  spec.dt = s.torch_model->dt();
  spec.substeps = 1;
  spec.body = "prism";
  spec.notes = "rbd-bench: untrained so3 model, torch::manual_seed(2024)";
  s.f32 = rbd::exporter::build_f32_model(spec);
  s.int8 = rbd::exporter::build_int8_model(spec, rbd::exporter::calibrate(s.f32, calib));
  s.x0 = to_tensor(s.frames.f0);
  s.x1 = to_tensor(s.frames.f1);
  return s;
}

Frames read_prism_frames() {
  const std::string a = rbd::bench::read_file(kSource + "/tests/golden/frames/prism_frame0.rgb");
  const std::string b = rbd::bench::read_file(kSource + "/tests/golden/frames/prism_frame1.rgb");
  if (a.size() != kImageBytes || b.size() != kImageBytes) throw std::runtime_error("prism golden frames: wrong size");
  return {{a.begin(), a.end()}, {b.begin(), b.end()}};
}

// Every benchmark measures the CPU time of the whole process, so that work on
// any helper thread (LibTorch's, were there one) would be counted too.
template <class F>
void register_bench(const char* name, F&& f) {
  benchmark::RegisterBenchmark(name, std::forward<F>(f))->MeasureProcessCPUTime();
}

// ---------------------------------------------------------------------------
// Runtime benchmarks.
struct RuntimeCase {
  std::string label;  // "int8", "f32", "prism-int8", "prism-f32"
  std::unique_ptr<RuntimeModel> rt;
  Frames frames;
  rbd::EstimatedState state{};
};

void register_runtime(RuntimeCase& c) {
  const std::string p = "runtime/" + c.label + "/";
  const std::uint8_t* f0 = c.frames.f0.data();
  const std::uint8_t* f1 = c.frames.f1.data();
  RuntimeModel* rt = c.rt.get();
  RuntimeCase* cp = &c;
  register_bench((p + "encode").c_str(), [rt, f0](benchmark::State& st) {
    rbd::Mat3 R{};
    for (auto _ : st) {
      if (rt->predictor.encode(f0, kImageBytes, &R) != rbd::Status::kOk) st.SkipWithError("encode failed");
      benchmark::DoNotOptimize(R);
    }
  });
  register_bench((p + "estimate_state").c_str(), [rt, f0, f1](benchmark::State& st) {
    rbd::EstimatedState s{};
    for (auto _ : st) {
      if (rt->predictor.estimate_state(f0, f1, kImageBytes, &s) != rbd::Status::kOk) st.SkipWithError("estimate failed");
      benchmark::DoNotOptimize(s);
    }
  });
  register_bench((p + "rollout_step").c_str(), [rt, cp](benchmark::State& st) {
    rbd::RigidBodyState out[1];
    for (auto _ : st) {
      if (rt->predictor.rollout(cp->state.state(), 1, out, 1) != rbd::Status::kOk) st.SkipWithError("rollout failed");
      benchmark::DoNotOptimize(out);
    }
  });
  register_bench((p + "rollout30").c_str(), [rt, cp](benchmark::State& st) {
    rbd::RigidBodyState out[kRolloutSteps];
    for (auto _ : st) {
      if (rt->predictor.rollout(cp->state.state(), kRolloutSteps, out, kRolloutSteps) != rbd::Status::kOk) {
        st.SkipWithError("rollout failed");
      }
      benchmark::DoNotOptimize(out);
    }
  });
  // The state fitted to 20 attitudes (the encoding of the 20 frames not
  // included: 20 x encode): a rollout of the benchmark state.
  register_bench((p + "estimate_state_fitted20").c_str(), [rt, cp](benchmark::State& st) {
    constexpr std::uint32_t kSeen = 20;
    rbd::RigidBodyState path[kSeen - 1];
    rbd::Mat3 seen[kSeen];
    if (rt->predictor.rollout(cp->state.state(), kSeen - 1, path, kSeen - 1) != rbd::Status::kOk) {
      st.SkipWithError("rollout failed");
      return;
    }
    seen[0] = cp->state.inertial_R_body;
    for (std::uint32_t i = 1; i < kSeen; ++i) seen[i] = rbd::quat_to_matrix(path[i - 1].inertial_q_body);
    rbd::EstimatedState s{};
    for (auto _ : st) {
      if (rt->predictor.estimate_state_fitted(seen, kSeen, &s) != rbd::Status::kOk) st.SkipWithError("fit failed");
      benchmark::DoNotOptimize(s);
    }
  });
  register_bench((p + "decode").c_str(), [rt, cp](benchmark::State& st) {
    std::uint8_t img[kImageBytes];
    for (auto _ : st) {
      if (rt->predictor.decode(cp->state.inertial_R_body, img, kImageBytes) != rbd::Status::kOk) {
        st.SkipWithError("decode failed");
      }
      benchmark::DoNotOptimize(img);
    }
  });
  register_bench((p + "full").c_str(), [rt, f0, f1](benchmark::State& st) {
    rbd::RigidBodyState out[kRolloutSteps];
    for (auto _ : st) {
      if (!rbd::bench::full_path(*rt, f0, f1, kImageBytes, out)) st.SkipWithError("full path failed");
      benchmark::DoNotOptimize(out);
    }
  });
  // The full path with the images: two frames -> state -> 30 attitudes -> 30 decoded images.
  if (rt->model.has_decoder) {
    register_bench((p + "full_decode30").c_str(), [rt, f0, f1](benchmark::State& st) {
      rbd::RigidBodyState out[kRolloutSteps];
      std::uint8_t img[kImageBytes];
      for (auto _ : st) {
        if (!rbd::bench::full_path(*rt, f0, f1, kImageBytes, out)) st.SkipWithError("full path failed");
        for (std::uint32_t k = 0; k < kRolloutSteps; ++k) {
          if (rt->predictor.decode(rbd::quat_to_matrix(out[k].inertial_q_body), img, kImageBytes) != rbd::Status::kOk) {
            st.SkipWithError("decode failed");
          }
          benchmark::DoNotOptimize(img);
        }
      }
    });
  }
}

#ifdef RBD_HAVE_XNNPACK
// XNNPACK (operator API, no thread pool: the calling thread) on the same
// model file's weights (xnnpack_networks.h), with the runtime's own
// rotation map, state and rollout: only the networks differ.
struct XnnCase {
  std::string label;  // "prism-f32", "prism-int8"
  RuntimeCase* rc = nullptr;
  std::unique_ptr<rbd::bench::xnn::XnnModel> xm;
};

void register_xnnpack(XnnCase& c) {
  const std::string p = "xnnpack/" + c.label + "/";
  const std::uint8_t* f0 = c.rc->frames.f0.data();
  const std::uint8_t* f1 = c.rc->frames.f1.data();
  rbd::bench::xnn::XnnModel* xm = c.xm.get();
  RuntimeModel* rt = c.rc->rt.get();
  RuntimeCase* cp = c.rc;
  register_bench((p + "encode").c_str(), [xm, f0](benchmark::State& st) {
    rbd::Mat3 R{};
    for (auto _ : st) {
      if (!xm->encode(f0, &R)) st.SkipWithError("encode failed");
      benchmark::DoNotOptimize(R);
    }
  });
  register_bench((p + "estimate_state").c_str(), [xm, f0, f1](benchmark::State& st) {
    rbd::EstimatedState s{};
    for (auto _ : st) {
      if (!xm->estimate_state(f0, f1, &s)) st.SkipWithError("estimate failed");
      benchmark::DoNotOptimize(s);
    }
  });
  register_bench((p + "decode").c_str(), [xm, cp](benchmark::State& st) {
    std::uint8_t img[kImageBytes];
    for (auto _ : st) {
      if (!xm->decode(cp->state.inertial_R_body, img)) st.SkipWithError("decode failed");
      benchmark::DoNotOptimize(img);
    }
  });
  auto full = [xm, rt, f0, f1](rbd::RigidBodyState out[kRolloutSteps]) {
    rbd::EstimatedState s{};
    return xm->estimate_state(f0, f1, &s) &&
           rt->predictor.rollout(s.state(), kRolloutSteps, out, kRolloutSteps) == rbd::Status::kOk;
  };
  register_bench((p + "full").c_str(), [full](benchmark::State& st) {
    rbd::RigidBodyState out[kRolloutSteps];
    for (auto _ : st) {
      if (!full(out)) st.SkipWithError("full path failed");
      benchmark::DoNotOptimize(out);
    }
  });
  register_bench((p + "full_decode30").c_str(), [full, xm](benchmark::State& st) {
    rbd::RigidBodyState out[kRolloutSteps];
    std::uint8_t img[kImageBytes];
    for (auto _ : st) {
      if (!full(out)) st.SkipWithError("full path failed");
      for (std::uint32_t k = 0; k < kRolloutSteps; ++k) {
        if (!xm->decode(rbd::quat_to_matrix(out[k].inertial_q_body), img)) st.SkipWithError("decode failed");
        benchmark::DoNotOptimize(img);
      }
    }
  });
}
#endif

// LibTorch float32, batch 1, one thread, eval mode, no autograd.
void register_libtorch(Seeded& s) {
  rbd::trainer::SequenceModel* m = s.torch_model.get();
  const torch::Tensor x0 = s.x0, x1 = s.x1;
  torch::Tensor R;
  {
    torch::NoGradGuard no_grad;
    R = m->encode(x0);
  }
  register_bench("libtorch/f32/encode", [m, x0](benchmark::State& st) {
    torch::NoGradGuard no_grad;
    for (auto _ : st) {
      torch::Tensor r = m->encode(x0);
      benchmark::DoNotOptimize(r.data_ptr<float>());
    }
  });
  register_bench("libtorch/f32/decode", [m, R](benchmark::State& st) {
    torch::NoGradGuard no_grad;
    for (auto _ : st) {
      torch::Tensor img = m->decode(R);
      benchmark::DoNotOptimize(img.data_ptr<float>());
    }
  });
  // The trainer's so3 predict from two encoded frames: log map, Pi = J omega,
  // RK4 30 steps, quaternions -> rotation matrices (the runtime's rollout30
  // row; its log map is part of estimate_state and costs well under 1 us).
  const torch::Tensor R1 = [&] {
    torch::NoGradGuard no_grad;
    return m->encode(x1);
  }();
  register_bench("libtorch/f32/rollout30", [m, R, R1](benchmark::State& st) {
    torch::NoGradGuard no_grad;
    for (auto _ : st) {
      const rbd::trainer::LatentRollout out = m->predict(R, R1, kRolloutSteps);
      benchmark::DoNotOptimize(out.inertial_R_body.data_ptr<float>());
    }
  });
  register_bench("libtorch/f32/full", [m, x0, x1](benchmark::State& st) {
    torch::NoGradGuard no_grad;
    for (auto _ : st) {
      const torch::Tensor R0 = m->encode(x0);
      const torch::Tensor R1 = m->encode(x1);
      const rbd::trainer::LatentRollout out = m->predict(R0, R1, kRolloutSteps);
      benchmark::DoNotOptimize(out.inertial_R_body.data_ptr<float>());
    }
  });
}

std::vector<std::int8_t> g_mac_a(kMacLength), g_mac_b(kMacLength);

void register_mac() {
  for (std::uint32_t i = 0; i < kMacLength; ++i) {
    g_mac_a[i] = static_cast<std::int8_t>(static_cast<int>((i * 37u) % 255u) - 127);
    g_mac_b[i] = static_cast<std::int8_t>(static_cast<int>((i * 101u + 7u) % 255u) - 127);
  }
  auto reg = [](const char* name, std::int32_t (*fn)(const std::int8_t*, const std::int8_t*, std::uint32_t) noexcept) {
    register_bench(name, [fn](benchmark::State& st) {
      const std::int8_t* a = g_mac_a.data();
      const std::int8_t* b = g_mac_b.data();
      for (auto _ : st) {
        benchmark::DoNotOptimize(a);
        benchmark::DoNotOptimize(b);
        std::int32_t r = fn(a, b, kMacLength);
        benchmark::DoNotOptimize(r);
      }
      st.counters["MAC/s"] = benchmark::Counter(static_cast<double>(kMacLength), benchmark::Counter::kIsIterationInvariantRate);
    });
  };
  reg("mac/int8_scalar", rbd_bench_dot_i8_scalar);
  reg("mac/int8_runtime_flags", rbd_bench_dot_i8_runtime_flags);
}

// ---------------------------------------------------------------------------
// Results: every repetition's time per operation, median over repetitions.
struct Collect : benchmark::ConsoleReporter {
  std::map<std::string, std::vector<double>> real_ns, cpu_ns;
  void ReportRuns(const std::vector<Run>& runs) override {
    for (const Run& r : runs) {
      if (r.run_type != Run::RT_Iteration || r.error_occurred) continue;
      const double to_ns = 1e9 / benchmark::GetTimeUnitMultiplier(r.time_unit);
      real_ns[r.run_name.function_name].push_back(r.GetAdjustedRealTime() * to_ns);
      cpu_ns[r.run_name.function_name].push_back(r.GetAdjustedCPUTime() * to_ns);
    }
    ConsoleReporter::ReportRuns(runs);
  }
};

double median(std::vector<double> v) {
  if (v.empty()) return -1.0;
  std::sort(v.begin(), v.end());
  const std::size_t n = v.size();
  return n % 2 == 1 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

// Runs `argv` (fork + exec) and returns its standard output.
std::string run_child(const std::vector<std::string>& args) {
  int fds[2];
  if (pipe(fds) != 0) return {};
  const pid_t pid = fork();
  if (pid == 0) {
    dup2(fds[1], 1);
    close(fds[0]);
    close(fds[1]);
    std::vector<char*> av;
    for (const std::string& a : args) av.push_back(const_cast<char*>(a.c_str()));
    av.push_back(nullptr);
    execv(av[0], av.data());
    _exit(127);
  }
  close(fds[1]);
  std::string out;
  char buf[512];
  ssize_t n;
  while ((n = read(fds[0], buf, sizeof buf)) > 0) out.append(buf, static_cast<std::size_t>(n));
  close(fds[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) return {};
  return out;
}

long field(const std::string& text, const std::string& key) {
  const std::size_t p = text.find(key + "=");
  if (p == std::string::npos) return -1;
  return std::strtol(text.c_str() + p + key.size() + 1, nullptr, 10);
}

std::string self_dir() {
  char buf[4096];
  const ssize_t n = readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) return ".";
  std::string p(buf, static_cast<std::size_t>(n));
  return p.substr(0, p.rfind('/'));
}

std::string write_temp(const std::string& bytes, const std::string& dir, const std::string& name) {
  const std::string path = dir + "/" + name;
  std::ofstream out(path, std::ios::binary);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  if (!out) throw std::runtime_error(path + ": cannot write");
  return path;
}

// The LibTorch peak in a child of its own: only the seeded model, one encode
// pair + predict + decode (no runtime, no benchmarks).
int libtorch_rss_child() {
  torch::set_num_threads(1);
  Seeded s = make_seeded();
  torch::NoGradGuard no_grad;
  for (int i = 0; i < 10; ++i) {
    const torch::Tensor R0 = s.torch_model->encode(s.x0), R1 = s.torch_model->encode(s.x1);
    const auto out = s.torch_model->predict(R0, R1, kRolloutSteps);
    const torch::Tensor img = s.torch_model->decode(out.inertial_R_body.select(1, 0));
    benchmark::DoNotOptimize(img.data_ptr<float>());
  }
  std::printf("vmhwm_kb=%ld\n", rbd::bench::proc_status_kb("VmHWM"));
  return 0;
}

// A table cell: nanoseconds as microseconds, "-" for a missing figure.
std::string table_us(double ns) {
  if (ns < 0) return std::string("-");
  char b[32];
  std::snprintf(b, sizeof b, ns < 1e4 ? "%.3f" : "%.1f", ns / 1e3);
  return std::string(b);
}

// A table cell: a / b as "N.NNx", "-" for a missing figure.
std::string table_ratio(double a, double b) {
  if (a < 0 || b <= 0) return std::string("-");
  char cell[32];
  std::snprintf(cell, sizeof cell, "%.2fx", a / b);
  return std::string(cell);
}

// RBD_KERNELS=portable: the runtime's portable kernels only; no-avx512: the
// kernels an x86-64 CPU without AVX-512 runs (AVX2, with AVX-VNNI where the
// CPU has it); avx2: AVX2 alone. Every choice gives the same bits
// (rbd::set_kernel_choice); anything else but unset or "auto" is refused.
void apply_kernel_choice_from_environment() {
  const char* v = std::getenv("RBD_KERNELS");
  const std::string choice = v == nullptr ? "auto" : v;
  if (choice == "portable") {
    rbd::set_kernel_choice(rbd::KernelChoice::kPortable);
  } else if (choice == "no-avx512") {
    rbd::set_kernel_choice(rbd::KernelChoice::kNoAvx512);
  } else if (choice == "avx2") {
    rbd::set_kernel_choice(rbd::KernelChoice::kAvx2);
  } else if (choice != "auto") {
    throw std::runtime_error("RBD_KERNELS=" + choice + ": auto, no-avx512, avx2 or portable");
  }
  std::printf("runtime kernels: %s (RBD_KERNELS=auto|no-avx512|avx2|portable)\n", choice.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  // Own flags first; the rest goes to Google Benchmark.
  std::string json_path, callgrind, model_path = kSource + "/models/prism.int8.rbdm";
  bool torch_rss = false;
  std::vector<char*> rest{argv[0]};
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if ((a == "--json" || a == "--callgrind-once" || a == "--model") && i + 1 < argc) {
      (a == "--json" ? json_path : a == "--model" ? model_path : callgrind) = argv[++i];
    } else if (a.rfind("--json=", 0) == 0) {
      json_path = a.substr(7);
    } else if (a == "--peak-rss-libtorch") {
      torch_rss = true;
    } else {
      rest.push_back(argv[i]);
    }
  }
  try {
    if (!callgrind.empty()) {
      const std::string exe = self_dir() + "/rbd-bench-runtime";
      execl(exe.c_str(), exe.c_str(), "--callgrind-once", callgrind.c_str(), "--model", model_path.c_str(),
            static_cast<char*>(nullptr));
      throw std::runtime_error(exe + ": cannot execute");
    }
    rbd::host::retain_freed_memory(argv);  // as rbd-train/-eval/-export run LibTorch
    apply_kernel_choice_from_environment();
    torch::set_num_threads(1);
    torch::set_num_interop_threads(1);
    if (torch_rss) return libtorch_rss_child();

    Seeded seeded = make_seeded();
    std::vector<std::unique_ptr<RuntimeCase>> cases;
    auto add = [&](const std::string& label, const std::string& bytes, const Frames& fr) {
      auto c = std::make_unique<RuntimeCase>();
      c->label = label;
      c->rt = std::make_unique<RuntimeModel>(bytes);
      if (!c->rt->error.empty()) throw std::runtime_error(label + ": " + c->rt->error);
      c->frames = fr;
      if (c->rt->predictor.estimate_state(fr.f0.data(), fr.f1.data(), kImageBytes, &c->state) != rbd::Status::kOk) {
        throw std::runtime_error(label + ": estimate_state failed on the benchmark frames");
      }
      cases.push_back(std::move(c));
    };
    const Frames prism = read_prism_frames();
    const std::string prism_int8 = rbd::bench::read_file(kSource + "/models/prism.int8.rbdm");
    const std::string prism_f32 = rbd::bench::read_file(kSource + "/models/prism.f32.rbdm");
    add("int8", seeded.int8, seeded.frames);
    add("f32", seeded.f32, seeded.frames);
    add("prism-int8", prism_int8, prism);
    add("prism-f32", prism_f32, prism);
    for (auto& c : cases) register_runtime(*c);
#ifdef RBD_HAVE_XNNPACK
    // The XNNPACK chains must agree with the runtime layer by layer (the
    // test xnnpack_agreement checks the same), or there are no XNNPACK rows.
    std::vector<std::unique_ptr<XnnCase>> xnn_cases;
    nlohmann::json xnn_agreement;
    for (auto& c : cases) {
      if (c->label != "prism-f32" && c->label != "prism-int8") continue;
      auto x = std::make_unique<XnnCase>();
      x->label = c->label;
      x->rc = c.get();
      x->xm = std::make_unique<rbd::bench::xnn::XnnModel>(c->rt->model);
      std::string why;
      const auto a = rbd::bench::xnn::check_agreement(c->rt->predictor, c->rt->model, *x->xm, c->frames.f0.data(), &why);
      if (a.empty()) throw std::runtime_error("xnnpack " + c->label + ": " + why);
      for (const auto& n : a) {
        double worst_q = 0, worst_rel = 0;
        for (const auto& l : n.layers) {
          if (l.int8) {
            worst_q = std::max(worst_q, l.max_abs_diff);
          } else {
            worst_rel = std::max(worst_rel, l.rel);
          }
        }
        std::printf("xnnpack %-10s %s: every layer within tolerance: %s (worst layer: int8 %g quanta, float %.3g relative)\n",
                    c->label.c_str(), n.network.c_str(), n.ok ? "yes" : "NO", worst_q, worst_rel);
        xnn_agreement[c->label][n.network] = {{"ok", n.ok}, {"worst_int8_quanta", worst_q}, {"worst_float_rel", worst_rel}};
        if (!n.ok) {
          std::fputs(rbd::bench::xnn::format_agreement(a).c_str(), stderr);
          throw std::runtime_error("xnnpack " + c->label + ": the XNNPACK chain disagrees with the runtime");
        }
      }
      xnn_cases.push_back(std::move(x));
    }
    for (auto& x : xnn_cases) register_xnnpack(*x);
#endif
    register_libtorch(seeded);
    register_mac();

    int bargc = static_cast<int>(rest.size());
    benchmark::Initialize(&bargc, rest.data());
    if (benchmark::ReportUnrecognizedArguments(bargc, rest.data())) return 2;
    Collect reporter;
    benchmark::RunSpecifiedBenchmarks(&reporter);

    // Peak resident memory, each in a process of its own.
    const std::string bin = self_dir();
    char tmpl[] = "/tmp/rbd-bench-XXXXXX";
    const char* tmp = mkdtemp(tmpl);
    if (tmp == nullptr) throw std::runtime_error("mkdtemp failed");
    const std::string t = tmp;
    const std::string fr0 = write_temp({seeded.frames.f0.begin(), seeded.frames.f0.end()}, t, "f0.rgb");
    const std::string fr1 = write_temp({seeded.frames.f1.begin(), seeded.frames.f1.end()}, t, "f1.rgb");
    const std::string m8 = write_temp(seeded.int8, t, "seeded.int8.rbdm");
    const std::string m32 = write_temp(seeded.f32, t, "seeded.f32.rbdm");
    std::map<std::string, std::string> rss_out;
    rss_out["int8"] = run_child({bin + "/rbd-bench-runtime", "--peak-rss", m8, fr0, fr1});
    rss_out["f32"] = run_child({bin + "/rbd-bench-runtime", "--peak-rss", m32, fr0, fr1});
    const std::string pf0 = kSource + "/tests/golden/frames/prism_frame0.rgb";
    const std::string pf1 = kSource + "/tests/golden/frames/prism_frame1.rgb";
    rss_out["prism-int8"] = run_child({bin + "/rbd-bench-runtime", "--peak-rss", kSource + "/models/prism.int8.rbdm", pf0, pf1});
    rss_out["prism-f32"] = run_child({bin + "/rbd-bench-runtime", "--peak-rss", kSource + "/models/prism.f32.rbdm", pf0, pf1});
    const std::string torch_out = run_child({bin + "/rbd-bench", "--peak-rss-libtorch"});
    for (const char* f : {"f0.rgb", "f1.rgb", "seeded.int8.rbdm", "seeded.f32.rbdm"}) std::remove((t + "/" + f).c_str());
    rmdir(tmp);

    // The tables: CPU time per operation is the primary figure (the machine
    // is shared and the benchmarks may run niced, which stretches real time
    // by waiting, not by work); real time is reported beside it.
    auto med = [&](const std::string& name) { return median(reporter.cpu_ns[name]); };
    auto med_real = [&](const std::string& name) { return median(reporter.real_ns[name]); };
    nlohmann::json j;
    j["note"] = "medians over Google Benchmark repetitions of the time per operation (ns); cpu is primary";
    j["repetitions"] = reporter.cpu_ns["runtime/int8/encode"].size();
    j["rollout_steps"] = kRolloutSteps;
    const char* ops[] = {"encode", "estimate_state", "rollout_step", "rollout30", "decode", "full", "full_decode30"};
    auto table = [&](const char* title, const char* key, std::map<std::string, std::vector<double>>& times) {
      auto m = [&](const std::string& name) { return median(times[name]); };
      std::printf("\nMedian %s time per operation, microseconds (repetitions: %zu)\n", title,
                  times["runtime/int8/encode"].size());
      std::printf("%-15s %11s %11s %11s %9s %9s %11s %11s\n", "operation", "rt int8", "rt f32", "LibTorch", "LT/int8",
                  "LT/f32", "prism int8", "prism f32");
      for (const char* op : ops) {
        const double i8 = m(std::string("runtime/int8/") + op), f32 = m(std::string("runtime/f32/") + op);
        const double lt = m(std::string("libtorch/f32/") + op);
        const double p8 = m(std::string("runtime/prism-int8/") + op), p32 = m(std::string("runtime/prism-f32/") + op);
        std::printf("%-15s %11s %11s %11s %9s %9s %11s %11s\n", op, table_us(i8).c_str(), table_us(f32).c_str(), table_us(lt).c_str(),
                    table_ratio(lt, i8).c_str(), table_ratio(lt, f32).c_str(), table_us(p8).c_str(), table_us(p32).c_str());
        nlohmann::json row;
        auto put = [&](const char* k, double ns) {
          if (ns >= 0) row[k] = ns;
        };
        put("runtime_int8_ns", i8);
        put("runtime_f32_ns", f32);
        put("libtorch_f32_ns", lt);
        put("prism_int8_ns", p8);
        put("prism_f32_ns", p32);
        if (lt >= 0 && i8 > 0) row["libtorch_over_int8"] = lt / i8;
        if (lt >= 0 && f32 > 0) row["libtorch_over_f32"] = lt / f32;
        j[key][op] = row;
      }
    };
    table("CPU", "median_cpu", reporter.cpu_ns);
    table("real", "median_real", reporter.real_ns);
#ifdef RBD_HAVE_XNNPACK
    j["xnnpack_agreement"] = xnn_agreement;
    auto xnn_table = [&](const char* title, const char* key, std::map<std::string, std::vector<double>>& times) {
      auto m = [&](const std::string& name) { return median(times[name]); };
      std::printf("\nAgainst XNNPACK (shipped prism models, batch 1, one thread): median %s time, microseconds;\n"
                  "ratio = runtime time / XNNPACK time (above 1: XNNPACK is faster)\n", title);
      std::printf("%-15s %11s %11s %8s %11s %11s %8s\n", "operation", "rt f32", "xnn f32", "rt/xnn", "rt int8", "xnn int8",
                  "rt/xnn");
      for (const char* op : {"encode", "estimate_state", "decode", "full", "full_decode30"}) {
        const double r32 = m(std::string("runtime/prism-f32/") + op), x32 = m(std::string("xnnpack/prism-f32/") + op);
        const double r8 = m(std::string("runtime/prism-int8/") + op), x8 = m(std::string("xnnpack/prism-int8/") + op);
        std::printf("%-15s %11s %11s %8s %11s %11s %8s\n", op, table_us(r32).c_str(), table_us(x32).c_str(), table_ratio(r32, x32).c_str(),
                    table_us(r8).c_str(), table_us(x8).c_str(), table_ratio(r8, x8).c_str());
        nlohmann::json row;
        auto put = [&](const char* k, double ns) {
          if (ns >= 0) row[k] = ns;
        };
        put("runtime_f32_ns", r32);
        put("xnnpack_f32_ns", x32);
        put("runtime_int8_ns", r8);
        put("xnnpack_int8_ns", x8);
        if (r32 >= 0 && x32 > 0) row["runtime_over_xnnpack_f32"] = r32 / x32;
        if (r8 >= 0 && x8 > 0) row["runtime_over_xnnpack_int8"] = r8 / x8;
        j["xnnpack"][key][op] = row;
      }
    };
    xnn_table("CPU", "median_cpu", reporter.cpu_ns);
    xnn_table("real", "median_real", reporter.real_ns);
#endif
    const double mac_scalar = static_cast<double>(kMacLength) / (med("mac/int8_scalar") * 1e-9);
    const double mac_vec = static_cast<double>(kMacLength) / (med("mac/int8_runtime_flags") * 1e-9);
    std::printf("\nMACs per frame and achieved rate (median CPU time; -: not measured, filtered out)\n");
    auto rate_cell = [](double mac_per_s) {
      char cell[16];
      if (mac_per_s > 0) {
        std::snprintf(cell, sizeof cell, "%7.1f", mac_per_s / 1e6);
      } else {
        std::snprintf(cell, sizeof cell, "%7s", "-");
      }
      return std::string(cell);
    };
    auto rate = [&](std::uint64_t macs, const std::string& name) {
      const double ns = med(name);
      return ns > 0 ? static_cast<double>(macs) / (ns * 1e-9) : 0.0;  // 0: not measured (filtered out)
    };
    for (auto& c : cases) {
      const rbd::Model& m = c->rt->model;
      const double enc_rate = rate(m.encoder.macs, "runtime/" + c->label + "/encode");
      const double dec_rate = rate(m.decoder.macs, "runtime/" + c->label + "/decode");
      std::printf("%-11s encoder %8llu MACs %s MMAC/s   decoder %8llu MACs %s MMAC/s", c->label.c_str(),
                  static_cast<unsigned long long>(m.encoder.macs), rate_cell(enc_rate).c_str(),
                  static_cast<unsigned long long>(m.decoder.macs), rate_cell(dec_rate).c_str());
      nlohmann::json e;
      e["encoder_macs"] = m.encoder.macs;
      e["decoder_macs"] = m.decoder.macs;
      e["encoder_mac_per_s"] = enc_rate;
      e["decoder_mac_per_s"] = dec_rate;
      e["model_bytes"] = c->rt->bytes;
      e["arena_bytes"] = rbd::required_arena_bytes(m);
      if (m.number_type == rbd::NumberType::kInt8 && enc_rate > 0 && mac_scalar > 0) {
        std::printf("   encoder at %.0f %% of the scalar int8 rate", 100.0 * enc_rate / mac_scalar);
        e["encoder_fraction_of_scalar_int8"] = enc_rate / mac_scalar;
        e["encoder_fraction_of_runtime_flags_int8"] = enc_rate / mac_vec;
      }
      std::printf("\n");
      const std::string& ro = rss_out[c->label];
      e["peak_rss_kb"] = field(ro, "vmhwm_kb");
      e["peak_rss_process_start_kb"] = field(ro, "start_vmhwm_kb");
      j["runtime"][c->label] = e;
    }
    {
      const double torch_enc_rate = rate(cases[1]->rt->model.encoder.macs, "libtorch/f32/encode");
      const double torch_dec_rate = rate(cases[1]->rt->model.decoder.macs, "libtorch/f32/decode");
      std::printf("libtorch    encoder %s MMAC/s   decoder %s MMAC/s (the same MAC counts)\n",
                  rate_cell(torch_enc_rate).c_str(), rate_cell(torch_dec_rate).c_str());
      j["libtorch"]["encoder_mac_per_s"] = torch_enc_rate;
      j["libtorch"]["decoder_mac_per_s"] = torch_dec_rate;
      j["libtorch"]["peak_rss_kb"] = field(torch_out, "vmhwm_kb");
    }
    std::printf("int8 dot product, %u elements: scalar %s MMAC/s, runtime flags %s MMAC/s\n", kMacLength,
                rate_cell(mac_scalar).c_str(), rate_cell(mac_vec).c_str());
    j["int8_mac_per_s"]["scalar"] = mac_scalar;
    j["int8_mac_per_s"]["runtime_flags"] = mac_vec;
    std::printf("\nPeak resident memory (VmHWM), each path in a process of its own:\n");
    for (auto& c : cases) {
      std::printf("  runtime %-11s %6ld kB (at process start %ld kB; model %zu B, arena %zu B)\n", c->label.c_str(),
                  field(rss_out[c->label], "vmhwm_kb"), field(rss_out[c->label], "start_vmhwm_kb"), c->rt->bytes,
                  rbd::required_arena_bytes(c->rt->model));
    }
    std::printf("  LibTorch f32         %6ld kB\n", field(torch_out, "vmhwm_kb"));
    std::printf("  this process (all)   %6ld kB\n", rbd::bench::proc_status_kb("VmHWM"));
    j["this_process_peak_rss_kb"] = rbd::bench::proc_status_kb("VmHWM");
    const double enc_ratio = med("libtorch/f32/encode") / med("runtime/int8/encode");
    const double full_ratio = med("libtorch/f32/full") / med("runtime/int8/full");
    const double enc_ratio_real = med_real("libtorch/f32/encode") / med_real("runtime/int8/encode");
    const double full_ratio_real = med_real("libtorch/f32/full") / med_real("runtime/int8/full");
    const bool targets_measured = med("libtorch/f32/encode") > 0 && med("runtime/int8/encode") > 0 &&
                                  med("libtorch/f32/full") > 0 && med("runtime/int8/full") > 0;
    if (targets_measured) {
      std::printf("\nTargets (LibTorch time / runtime int8 time, CPU; real in brackets):\n"
                  "  int8 encode >= 5x:  %.2fx [%.2fx] (%s)\n  full path  >= 10x: %.2fx [%.2fx] (%s)\n",
                  enc_ratio, enc_ratio_real, enc_ratio >= 5 ? "holds" : "does not hold", full_ratio,
                  full_ratio_real, full_ratio >= 10 ? "holds" : "does not hold");
    } else {
      std::printf("\nTargets (LibTorch against the runtime's int8): not measured, the filter left their rows out\n");
    }
    j["targets"]["encode_int8_vs_libtorch"] = enc_ratio;
    j["targets"]["full_int8_vs_libtorch"] = full_ratio;
    j["targets"]["encode_int8_vs_libtorch_real"] = enc_ratio_real;
    j["targets"]["full_int8_vs_libtorch_real"] = full_ratio_real;
    if (!json_path.empty()) {
      std::ofstream out(json_path);
      out << j.dump(2) << "\n";
      if (!out) throw std::runtime_error(json_path + ": cannot write");
    }
    benchmark::Shutdown();
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-bench: %s\n", e.what());
    return 1;
  }
}
