// rbd-requantize: a float32 model file -> a new int8 file, calibrated on a
// dataset's training frames, without the training checkpoint. For a model
// whose run directory is gone, or to try another calibration on a shipped
// float file; rbd-export does the same from a run.
#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "atomic_output.h"
#include "quantisation_report.h"
#include "model_reader.h"
#include "range_search.h"

namespace {
namespace fs = std::filesystem;
using rbd::host::read_file;
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Quantise a float32 model file to int8 again: calibrates the activation ranges on a dataset's training\n"
      "frames in the flight runtime (as rbd-export does from a run), writes OUT.int8.rbdm and OUT.report.json\n"
      "(rbd-export's report: calibration, range search, int8 vs float32 latent attitude and 30-step pixel MSE\n"
      "on test trajectories). The networks, J, dt and provenance are the float file's."};
  std::string model_path, data_dir, split_file, out, float_report, calib_method = "mse", range_search = "output",
              bias_correction = "on";
  int calib_frames = 512, report_trajectories = 50, noise_trajectories = 100;
  std::int64_t noise_window = rbd::exporter::kNoiseWindow;
  bool rewrite_float = false;
  double calib_percentile = 99.99;
  app.add_option("--model", model_path, "float32 model file (.f32.rbdm)")->required()->check(CLI::ExistingFile);
  app.add_option("--data", data_dir, "dataset folder the model was trained on (its training frames calibrate)")
      ->required()->check(CLI::ExistingDirectory);
  app.add_option("--split-file", split_file,
                 "the run's split.json; default: the trainer's default split of the dataset (seed 0)")
      ->check(CLI::ExistingFile);
  app.add_option("--out", out, "output path prefix, e.g. models/cube")->required();
  app.add_option("--calib-frames", calib_frames, "training frames for calibration")->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app.add_option("--calib-method", calib_method, "activation ranges: minmax, percentile or mse (as rbd-export)")
      ->check(CLI::IsMember({"minmax", "percentile", "mse"}))->capture_default_str();
  app.add_option("--calib-percentile", calib_percentile, "with --calib-method percentile: the upper percentile kept")
      ->check(CLI::Range(50.0, 100.0))->capture_default_str();
  app.add_option("--range-search", range_search, "after the calibration: none or output (as rbd-export)")
      ->check(CLI::IsMember({"none", "output"}))->capture_default_str();
  app.add_option("--bias-correction", bias_correction,
                 "after the range search: on (shift each int8 conv and dense layer's bias by its output channels' "
                 "mean difference from float32 on the calibration frames, kept where the output cost falls) or off")
      ->check(CLI::IsMember({"on", "off"}))->capture_default_str();
  app.add_option("--float-report", float_report,
                 "the float file's rbd-export report: its LibTorch vs runtime float32 check (which needs the "
                 "checkpoint) and its run's path are carried over")
      ->check(CLI::ExistingFile);
  app.add_option("--report-trajectories", report_trajectories, "test trajectories scored in the report")
      ->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--noise-trajectories", noise_trajectories,
                 "validation trajectories whose state-fit residuals calibrate the attitude noise (as rbd-export)")
      ->check(CLI::Range(1, 100000))->capture_default_str();
  app.add_option("--noise-window", noise_window,
                 "frames per validation sequence of the attitude noise calibration (the filter sees the first 10)")
      ->check(CLI::Range(12, 256))->capture_default_str();
  app.add_flag("--rewrite-float", rewrite_float,
               "also write OUT.f32.rbdm: the float file with its own calibrated attitude noise (format version 2); "
               "its networks, J, dt and provenance are unchanged");
  CLI11_PARSE(app, argc, argv);
  try {
    const auto start = std::chrono::steady_clock::now();
    const std::string f32 = read_file(model_path);
    rbd::exporter::ModelSpec spec = rbd::exporter::spec_from_f32_model(f32);
    nlohmann::json earlier;  // the float file's earlier report, checked before the work
    if (!float_report.empty()) {
      earlier = nlohmann::json::parse(read_file(float_report));
      if (earlier.at("files").at("f32_bytes").get<std::size_t>() != f32.size()) {
        throw std::runtime_error(float_report + ": the report of another float file (f32_bytes differ)");
      }
    }
    const rbd::trainer::Dataset data(data_dir);
    const std::string hash = rbd::exporter::warn_unless_recorded_dataset("rbd-requantize", data_dir, spec);
    const rbd::trainer::Split split = rbd::exporter::split_or_default(data, split_file);
    spec.notes = "int8, requantised from " + fs::path(model_path).filename().string();

    rbd::exporter::CalibrationOptions options;
    options.method = rbd::exporter::parse_calibration_method(calib_method);
    options.percentile = calib_percentile;
    const std::vector<std::vector<std::uint8_t>> calib = rbd::exporter::calibration_frames(data, split, calib_frames);
    rbd::exporter::Calibration cal = rbd::exporter::calibrate(f32, calib, options);
    nlohmann::json int8_steps, noise;
    rbd::exporter::ModelSpec int8_spec;
    std::vector<std::int64_t> noise_val = split.val;
    noise_val.resize(std::min<std::size_t>(noise_val.size(), static_cast<std::size_t>(noise_trajectories)));
    const auto noise_seq = rbd::exporter::noise_sequences(data, noise_val, noise_window);
    const std::string i8_without_noise = rbd::exporter::quantise_int8(
        spec, f32, calib, &cal, {range_search, bias_correction == "on"}, &int8_steps, &int8_spec);
    const std::string i8 = rbd::exporter::add_attitude_noise(
        i8_without_noise, int8_spec, noise_seq, static_cast<std::size_t>(data.image_bytes()), rbd::exporter::kNoiseObserved,
        [&cal](const rbd::exporter::ModelSpec& s) { return rbd::exporter::build_int8_model(s, cal); }, &noise["int8"]);
    std::string f32_out;
    if (rewrite_float) {
      rbd::exporter::ModelSpec float_spec = rbd::exporter::spec_from_f32_model(f32);
      f32_out = rbd::exporter::add_attitude_noise(f32, float_spec, noise_seq, static_cast<std::size_t>(data.image_bytes()),
                                                  rbd::exporter::kNoiseObserved, rbd::exporter::build_f32_model,
                                                  &noise["f32"]);
    }

    rbd::exporter::RuntimeModel rt32(rewrite_float ? f32_out : f32), rt8(i8);
    const std::string f32_path = rewrite_float ? out + ".f32.rbdm" : model_path;
    std::vector<std::int64_t> test = split.test;
    test.resize(std::min<std::size_t>(test.size(), static_cast<std::size_t>(report_trajectories)));
    const rbd::exporter::Int8Comparison comparison = rbd::exporter::compare_int8_with_f32(rt32, rt8, data, test, 30);

    nlohmann::json report;
    report["run"] = spec.run;
    report["checkpoint"] = spec.checkpoint;
    report["dataset"] = fs::proximate(data_dir).string();
    report["dataset_hash"] = hash;
    report["requantised_from"] = {{"model", model_path}, {"split", split_file.empty() ? "default (seed 0)" : split_file}};
    rbd::exporter::add_int8_report(&report, f32_path, out + ".int8.rbdm", rt32, rt8, comparison);
    report["attitude_noise"] = noise;
    report["calibration"] = {{"frames", cal.frames}, {"method", rbd::exporter::describe(options)}, {"range_search", int8_steps["range_search"]},
                             {"bias_correction", int8_steps["bias_correction"]}};
    if (!earlier.is_null()) {
      report["libtorch_vs_runtime_f32"] = earlier.at("libtorch_vs_runtime_f32");
      report["run"] = earlier.value("run", spec.run);  // the run's path, where the file records its name only
    }
    report["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    if (!fs::path(out).parent_path().empty()) fs::create_directories(fs::path(out).parent_path());
    if (rewrite_float) {
      rbd::host::write_file_atomic(out + ".f32.rbdm", f32_out);
      std::printf("wrote %s.f32.rbdm (%zu bytes)\n", out.c_str(), f32_out.size());
    }
    rbd::host::write_file_atomic(out + ".int8.rbdm", i8);
    rbd::host::write_file_atomic(out + ".report.json", report.dump(2) + "\n");
    std::printf("wrote %s.int8.rbdm (%zu bytes), %s.report.json\n", out.c_str(), i8.size(), out.c_str());
    rbd::exporter::print_int8_comparison(comparison);
    rbd::exporter::print_attitude_noise(noise);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-requantize: %s\n", e.what());
    return 1;
  }
}
