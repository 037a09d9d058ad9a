// rbd-export: a trained run (LibTorch checkpoint) -> float32 and int8 model
// files for the flight runtime, with a quantisation report.
#include <CLI/CLI.hpp>
#include <Eigen/Geometry>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include "atomic_output.h"
#include "dataset.h"
#include "memory.h"
#include "model_builder.h"
#include "progress.h"
#include "quantisation_report.h"
#include "range_search.h"
#include "rbd/network.h"
#include "rbd/predictor.h"
#include "rbd/so3.h"
#include "run_io.h"
#include "torch_networks.h"

namespace {
namespace fs = std::filesystem;
using rbd::exporter::RuntimeModel;

// The runtime's float32 file against LibTorch on every fifth frame of the
// test trajectories: the encoder's rotation, and the decoder's output from
// LibTorch's rotation.
struct LibTorchCheck {
  double max_R_entry = 0.0, max_decoder_output = 0.0;
};
LibTorchCheck check_runtime_f32(rbd::trainer::SequenceModel& model, RuntimeModel& rt32,
                                const rbd::trainer::Dataset& data, const std::vector<std::int64_t>& trajectories) {
  LibTorchCheck check;
  const std::size_t bytes = static_cast<std::size_t>(data.image_bytes());
  std::vector<float> buf0(rt32.model.decoder.buffer_elements[0] + 16), buf1(rt32.model.decoder.buffer_elements[1] + 16);
  for (std::int64_t k : trajectories) {
    const torch::Tensor frames = rbd::trainer::load_frames(data, {{k, 0}}, data.frames(), torch::kCPU)[0];
    const torch::Tensor R_torch = model.encode(frames).contiguous();
    const torch::Tensor img_torch = model.decode(R_torch).contiguous();
    for (std::int64_t t = 0; t < data.frames(); t += 5) {
      rbd::Mat3 R32{};
      if (rt32.predictor.encode(data.image(k, t), bytes, &R32) != rbd::Status::kOk) continue;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
          check.max_R_entry =
              std::max(check.max_R_entry, std::fabs(static_cast<double>(R32.m[r][c]) - R_torch[t][r][c].item<double>()));
      for (int c = 0; c < 2; ++c)
        for (int r = 0; r < 3; ++r) buf0[static_cast<std::size_t>(3 * c + r)] = R_torch[t][r][c].item<float>();
      void* const buffers[2] = {buf0.data(), buf1.data()};
      const void* outp = nullptr;
      (void)rbd::run_network(rt32.model, rbd::NetworkId::kDecoder, buffers, &outp);
      const float* y = static_cast<const float*>(outp);
      const torch::Tensor ref = img_torch[t].flatten();
      const float* expected = ref.data_ptr<float>();
      for (std::int64_t i = 0; i < ref.numel(); ++i)
        check.max_decoder_output = std::max(check.max_decoder_output, std::fabs(static_cast<double>(y[i] - expected[i])));
    }
  }
  return check;
}

}  // namespace

int main(int argc, char** argv) {
  rbd::host::retain_freed_memory(argv);  // memory.h: large tensors are reused, not faulted in again
  CLI::App app{
      "Export a trained so3 run to the flight runtime: folds BatchNorm, writes OUT.f32.rbdm, calibrates\n"
      "activation ranges on training frames with the runtime's float kernels, quantises to int8\n"
      "(OUT.int8.rbdm) and writes OUT.report.json: LibTorch vs runtime float agreement, float vs int8\n"
      "latent attitude difference and the 30-step pixel MSE of both on test trajectories."};
  std::string run_dir, out, checkpoint = "best";
  int calib_frames = 512;
  std::string calib_method = "mse";
  double calib_percentile = 99.99;
  std::string range_search = "output", bias_correction = "on";
  int report_trajectories = 100, noise_trajectories = 100;
  std::int64_t noise_window = rbd::exporter::kNoiseWindow;
  std::int64_t horizon = 30;
  int threads = 2;
  app.add_option("--run", run_dir, "run directory of rbd-train")->required();
  app.add_option("--checkpoint", checkpoint, "best or last")->check(CLI::IsMember({"best", "last"}))->capture_default_str();
  app.add_option("--out", out, "output path prefix, e.g. models/prism")->required();
  app.add_option("--calib-frames", calib_frames, "training frames for calibration")->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app.add_option("--calib-method", calib_method,
                 "activation ranges: minmax (all values seen), percentile (--calib-percentile) or mse (least "
                 "expected squared quantisation error per tensor)")
      ->check(CLI::IsMember({"minmax", "percentile", "mse"}))->capture_default_str();
  app.add_option("--calib-percentile", calib_percentile, "with --calib-method percentile: the upper percentile kept")
      ->check(CLI::Range(50.0, 100.0))->capture_default_str();
  app.add_option("--range-search", range_search,
                 "after the calibration: none, or output (tensor by tensor, keep the ranges that bring the int8 "
                 "networks' outputs closest to float32's on the calibration frames; docs/model-format.md)")
      ->check(CLI::IsMember({"none", "output"}))->capture_default_str();
  app.add_option("--bias-correction", bias_correction,
                 "after the range search: on (shift each int8 conv and dense layer's bias by its output channels' "
                 "mean difference from float32 on the calibration frames, kept where the output cost falls) or off")
      ->check(CLI::IsMember({"on", "off"}))->capture_default_str();
  app.add_option("--report-trajectories", report_trajectories, "test trajectories scored in the report")
      ->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--noise-trajectories", noise_trajectories,
                 "validation trajectories whose state-fit residuals calibrate each file's attitude noise (the attitude "
                 "filter's measurement noise; docs/model-format.md)")
      ->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--noise-window", noise_window,
                 "frames per validation sequence of the attitude noise calibration (the filter sees the first 10)")
      ->check(CLI::Range(12, 256))->capture_default_str();
  app.add_option("--horizon", horizon, "predicted frames scored (frames 2 .. horizon + 1)")->capture_default_str();
  app.add_option("--threads", threads, "LibTorch threads")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    torch::set_num_threads(threads);
    torch::NoGradGuard no_grad;
    const auto start = std::chrono::steady_clock::now();
    const rbd::trainer::RunConfig cfg = rbd::trainer::read_run_config(run_dir);
    if (cfg.model != rbd::trainer::ModelKind::kSo3) {
      throw std::runtime_error(run_dir + ": only so3 runs can be exported (the runtime predicts with the learned J)");
    }
    const std::string diagnostic = cfg.json.value("diagnostic", std::string());
    if (!diagnostic.empty()) {
      throw std::runtime_error(run_dir + ": a diagnostic run (--diagnostic " + diagnostic +
                               ", trained against the true attitudes) is a reference curve, not a model: "
                               "it is not exported");
    }
    const std::string ckpt = run_dir + "/checkpoint_" + checkpoint + ".pt";
    auto model = rbd::trainer::load_model(cfg, ckpt, torch::kCPU);
    model->eval();

    const rbd::trainer::Dataset data(cfg.data_dir);
    std::ifstream split_in(run_dir + "/split.json");
    if (!split_in) throw std::runtime_error(run_dir + "/split.json: missing");
    const rbd::trainer::Split split = rbd::trainer::split_from_json(nlohmann::json::parse(split_in));

    rbd::exporter::ModelSpec spec;
    spec.encoder = rbd::exporter::torch_encoder_network(*model);
    spec.decoder = rbd::exporter::torch_decoder_network(*model);
    const torch::Tensor J = model->inertia().to(torch::kCPU, torch::kFloat64).contiguous();
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) spec.J(r, c) = J[r][c].item<double>();
    spec.dt = cfg.dt;
    spec.substeps = static_cast<std::uint32_t>(cfg.substeps);
    spec.body = data.meta().body;
    spec.dataset = fs::proximate(cfg.data_dir).string();  // relative to the working directory where possible
    spec.dataset_hash = rbd::exporter::dataset_fnv1a(cfg.data_dir);
    spec.run = fs::path(run_dir).filename().string();
    spec.checkpoint = checkpoint;
    std::vector<std::int64_t> noise_val = split.val;
    noise_val.resize(std::min<std::size_t>(noise_val.size(), static_cast<std::size_t>(noise_trajectories)));
    const auto noise_seq = rbd::exporter::noise_sequences(data, noise_val, noise_window);
    nlohmann::json noise_f32, noise_int8;
    const std::string f32 = rbd::exporter::add_attitude_noise(rbd::exporter::build_f32_model(spec), spec, noise_seq,
                                                              static_cast<std::size_t>(data.image_bytes()),
                                                              rbd::exporter::kNoiseObserved,
                                                              rbd::exporter::build_f32_model, &noise_f32);

    const std::vector<std::vector<std::uint8_t>> calib = rbd::exporter::calibration_frames(data, split, calib_frames);
    rbd::exporter::CalibrationOptions calib_options;
    calib_options.method = rbd::exporter::parse_calibration_method(calib_method);
    calib_options.percentile = calib_percentile;
    rbd::exporter::Calibration cal = rbd::exporter::calibrate(f32, calib, calib_options);
    nlohmann::json int8_steps;
    rbd::exporter::ModelSpec int8_spec;
    const std::string i8_without_noise = rbd::exporter::quantise_int8(
        spec, f32, calib, &cal, {range_search, bias_correction == "on"}, &int8_steps, &int8_spec);
    const std::string i8 = rbd::exporter::add_attitude_noise(
        i8_without_noise, int8_spec, noise_seq, static_cast<std::size_t>(data.image_bytes()), rbd::exporter::kNoiseObserved,
        [&cal](const rbd::exporter::ModelSpec& s) { return rbd::exporter::build_int8_model(s, cal); }, &noise_int8);

    // Report on test trajectories.
    RuntimeModel rt32(f32), rt8(i8);
    std::vector<std::int64_t> test = split.test;
    test.resize(std::min<std::size_t>(test.size(), static_cast<std::size_t>(report_trajectories)));
    const LibTorchCheck check = check_runtime_f32(*model, rt32, data, test);
    const rbd::exporter::Int8Comparison comparison = rbd::exporter::compare_int8_with_f32(rt32, rt8, data, test, horizon);
    nlohmann::json report;
    report["run"] = fs::proximate(run_dir).string();
    report["checkpoint"] = checkpoint;
    report["dataset"] = spec.dataset;
    report["dataset_hash"] = spec.dataset_hash;
    rbd::exporter::add_int8_report(&report, out + ".f32.rbdm", out + ".int8.rbdm", rt32, rt8, comparison);
    report["calibration"] = {{"frames", cal.frames}, {"method", rbd::exporter::describe(calib_options)},
                             {"range_search", int8_steps["range_search"]},
                             {"bias_correction", int8_steps["bias_correction"]}};
    report["attitude_noise"] = {{"f32", noise_f32}, {"int8", noise_int8}};
    report["libtorch_vs_runtime_f32"] = {{"max_abs_R_entry_difference", check.max_R_entry},
                                         {"max_abs_decoder_output_difference", check.max_decoder_output}};
    report["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (!fs::path(out).parent_path().empty()) fs::create_directories(fs::path(out).parent_path());
    rbd::host::write_file_atomic(out + ".f32.rbdm", f32);
    rbd::host::write_file_atomic(out + ".int8.rbdm", i8);
    rbd::host::write_file_atomic(out + ".report.json", report.dump(2) + "\n");
    std::printf("wrote %s.f32.rbdm (%zu bytes), %s.int8.rbdm (%zu bytes, %.1f%%), %s.report.json\n", out.c_str(), f32.size(),
                out.c_str(), i8.size(), 100.0 * static_cast<double>(i8.size()) / static_cast<double>(f32.size()), out.c_str());
    std::printf("LibTorch vs runtime float32: max |R| difference %.2e, max decoder output difference %.2e\n",
                check.max_R_entry, check.max_decoder_output);
    rbd::exporter::print_int8_comparison(comparison);
    rbd::exporter::print_attitude_noise(report["attitude_noise"]);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-export: %s\n", e.what());
    return 1;
  }
}
