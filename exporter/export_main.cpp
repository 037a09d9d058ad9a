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
#include "dataset_frames.h"
#include "range_search.h"
#include "rbd/network.h"
#include "rbd/predictor.h"
#include "rbd/so3.h"
#include "run_io.h"
#include "torch_networks.h"

namespace {
namespace fs = std::filesystem;
using rbd::exporter::RuntimeModel;

Eigen::Matrix3d to_eigen(const rbd::Mat3& m) {
  Eigen::Matrix3d e;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) e(r, c) = static_cast<double>(m.m[r][c]);
  return e;
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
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
  std::string range_search = "output";
  int report_trajectories = 100;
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
  app.add_option("--report-trajectories", report_trajectories, "test trajectories scored in the report")
      ->check(CLI::Range(1, 100000))->capture_default_str();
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
    const std::string f32 = rbd::exporter::build_f32_model(spec);

    const std::vector<std::vector<std::uint8_t>> calib = rbd::exporter::calibration_frames(data, split, calib_frames);
    const std::size_t bytes = static_cast<std::size_t>(data.image_bytes());
    rbd::exporter::CalibrationOptions calib_options;
    calib_options.method = rbd::exporter::parse_calibration_method(calib_method);
    calib_options.percentile = calib_percentile;
    rbd::exporter::Calibration cal = rbd::exporter::calibrate(f32, calib, calib_options);
    nlohmann::json search_report = {{"method", range_search}};
    if (range_search == "output") {
      const rbd::exporter::RangeSearchResult r = rbd::exporter::search_ranges(spec, f32, calib, &cal);
      search_report.update({{"frames", r.frames}, {"evaluations", r.evaluations}, {"changes_kept", r.changed},
                            {"encoder_capped_chordal_sq", {{"before", r.encoder_before}, {"after", r.encoder_after}}},
                            {"decoder_pixel_mse", {{"before", r.decoder_before}, {"after", r.decoder_after}}}});
      std::printf("range search: encoder cost %.4g -> %.4g, decoder pixel MSE %.4g -> %.4g (%zu evaluations)\n",
                  r.encoder_before, r.encoder_after, r.decoder_before, r.decoder_after, r.evaluations);
    }
    const std::string i8 = rbd::exporter::build_int8_model(spec, cal);

    // Report on test trajectories.
    RuntimeModel rt32(f32), rt8(i8);
    const std::int64_t n_report = std::min<std::int64_t>(report_trajectories, static_cast<std::int64_t>(split.test.size()));
    horizon = std::min<std::int64_t>(horizon, data.frames() - 2);
    double max_R_diff = 0.0, max_decoder_diff = 0.0;
    std::vector<double> angle_deg, mse32, mse8;
    int refused32 = 0, refused8 = 0;
    rbd::host::ProgressBar bar("report", n_report);
    for (std::int64_t j = 0; j < n_report; ++j) {
      const std::int64_t k = split.test[static_cast<std::size_t>(j)];
      const torch::Tensor frames = rbd::trainer::load_frames(data, {{k, 0}}, data.frames(), torch::kCPU)[0];
      const torch::Tensor R_torch = model->encode(frames).contiguous();
      const torch::Tensor img_torch = model->decode(R_torch).contiguous();
      for (std::int64_t t = 0; t < data.frames(); t += 5) {
        rbd::Mat3 R32{}, R8{};
        const rbd::Status s32 = rt32.predictor.encode(data.image(k, t), bytes, &R32);
        const rbd::Status s8 = rt8.predictor.encode(data.image(k, t), bytes, &R8);
        if (s32 != rbd::Status::kOk || s8 != rbd::Status::kOk) continue;
        for (int r = 0; r < 3; ++r)
          for (int c = 0; c < 3; ++c)
            max_R_diff = std::max(max_R_diff, std::fabs(static_cast<double>(R32.m[r][c]) - R_torch[t][r][c].item<double>()));
        angle_deg.push_back(Eigen::AngleAxisd(to_eigen(R32).transpose() * to_eigen(R8)).angle() * 180.0 / M_PI);
        // Decoder, float: the runtime's network output against LibTorch's, from LibTorch's rotation.
        std::vector<float> buf0(rt32.model.decoder.buffer_elements[0] + 16), buf1(rt32.model.decoder.buffer_elements[1] + 16);
        for (int c = 0; c < 2; ++c)
          for (int r = 0; r < 3; ++r) buf0[static_cast<std::size_t>(3 * c + r)] = R_torch[t][r][c].item<float>();
        void* const buffers[2] = {buf0.data(), buf1.data()};
        const void* outp = nullptr;
        (void)rbd::run_network(rt32.model, rbd::NetworkId::kDecoder, buffers, &outp);
        const float* y = static_cast<const float*>(outp);
        const torch::Tensor ref = img_torch[t].flatten();
        const float* r = ref.data_ptr<float>();
        for (std::int64_t i = 0; i < ref.numel(); ++i) max_decoder_diff = std::max(max_decoder_diff, std::fabs(static_cast<double>(y[i] - r[i])));
      }
      // Both files are scored on the trajectories that both predict.
      const std::optional<double> e32 = rbd::exporter::runtime_rollout_mse(rt32, data, k, horizon);
      const std::optional<double> e8 = rbd::exporter::runtime_rollout_mse(rt8, data, k, horizon);
      refused32 += !e32;
      refused8 += !e8;
      if (e32 && e8) {
        mse32.push_back(1e3 * *e32);
        mse8.push_back(1e3 * *e8);
      }
      bar.update(j + 1);
    }
    bar.finish();
    const auto [m32, s32] = rbd::exporter::mean_std(mse32);
    const auto [m8, s8] = rbd::exporter::mean_std(mse8);
    nlohmann::json report;
    report["run"] = fs::proximate(run_dir).string();
    report["checkpoint"] = checkpoint;
    report["dataset"] = spec.dataset;
    report["dataset_hash"] = spec.dataset_hash;
    report["files"] = {{"f32", out + ".f32.rbdm"}, {"int8", out + ".int8.rbdm"}, {"f32_bytes", f32.size()},
                       {"int8_bytes", i8.size()}, {"int8_over_f32", static_cast<double>(i8.size()) / static_cast<double>(f32.size())}};
    report["arena_bytes"] = {{"f32", rbd::required_arena_bytes(rt32.model)}, {"int8", rbd::required_arena_bytes(rt8.model)}};
    report["calibration"] = {{"frames", cal.frames}, {"method", rbd::exporter::describe(calib_options)},
                             {"range_search", search_report}};
    report["libtorch_vs_runtime_f32"] = {{"max_abs_R_entry_difference", max_R_diff},
                                         {"max_abs_decoder_output_difference", max_decoder_diff}};
    report["int8_vs_f32_latent_attitude_deg"] = {{"median", median(angle_deg)},
                                                 {"max", angle_deg.empty() ? 0.0 : *std::max_element(angle_deg.begin(), angle_deg.end())},
                                                 {"frames", angle_deg.size()}};
    report["pixel_mse_x1e3"] = {{"horizon", horizon}, {"trajectories", mse32.size()},
                                {"refused_by_the_runtime", {{"f32", refused32}, {"int8", refused8}}},
                                {"f32", {{"mean", m32}, {"std", s32}}}, {"int8", {{"mean", m8}, {"std", s8}}},
                                {"int8_over_f32", m32 > 0 ? m8 / m32 : 0.0}};
    report["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (!fs::path(out).parent_path().empty()) fs::create_directories(fs::path(out).parent_path());
    rbd::host::write_file_atomic(out + ".f32.rbdm", f32);
    rbd::host::write_file_atomic(out + ".int8.rbdm", i8);
    rbd::host::write_file_atomic(out + ".report.json", report.dump(2) + "\n");
    std::printf("wrote %s.f32.rbdm (%zu bytes), %s.int8.rbdm (%zu bytes, %.1f%%), %s.report.json\n", out.c_str(), f32.size(),
                out.c_str(), i8.size(), 100.0 * static_cast<double>(i8.size()) / static_cast<double>(f32.size()), out.c_str());
    std::printf("LibTorch vs runtime float32: max |R| difference %.2e, max decoder output difference %.2e\n", max_R_diff,
                max_decoder_diff);
    std::printf("int8 vs float32 latent attitude: median %.3f deg, max %.3f deg over %zu test frames\n",
                median(angle_deg), report["int8_vs_f32_latent_attitude_deg"]["max"].get<double>(), angle_deg.size());
    std::printf("%lld-step pixel MSE x1e3 on %zu test trajectories (runtime): float32 %.3f +- %.3f, int8 %.3f +- %.3f\n",
                static_cast<long long>(horizon), mse32.size(), m32, s32, m8, s8);
    if (refused32 + refused8 > 0) {
      std::printf("refused by the runtime (two-frame state or rollout), left out of both: float32 %d, int8 %d of %lld\n",
                  refused32, refused8, static_cast<long long>(n_report));
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-export: %s\n", e.what());
    return 1;
  }
}
