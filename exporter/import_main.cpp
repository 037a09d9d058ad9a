// rbd-import: a float32 model file -> an rbd-run directory (config.json,
// split.json, checkpoint_{last,best}.pt) holding the file's networks and J
// in the trainer's so3 model (model_import.h). For a shipped model whose
// run directory is gone: rbd-eval scores it in LibTorch, rbd-baseline
// learns its baselines on its encoder, rbd-train --init-from trains it on.
#include <CLI/CLI.hpp>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "atomic_output.h"
#include "dataset.h"
#include "model_import.h"
#include "model_reader.h"
#include "quantisation_report.h"
#include "range_search.h"
#include "rbd/network.h"
#include "run_io.h"

namespace {
namespace fs = std::filesystem;
using nlohmann::json;

using rbd::host::read_file;

struct Check {
  std::int64_t frames = 0;
  double max_R = 0.0;    // max |R_torch - R_runtime| over entries
  double max_img = 0.0;  // max |decoded_torch - decoded_runtime| over pixels, [0, 1] scale
};

// The imported LibTorch model against the file in the flight runtime's
// float32 kernels, on the first frame of up to `count` trajectories.
Check check_against_runtime(rbd::trainer::SequenceModel& model, const std::string& f32, const rbd::trainer::Dataset& data,
                            const std::vector<std::int64_t>& trajectories, std::int64_t count) {
  rbd::exporter::RuntimeModel rt(f32);
  std::vector<std::pair<std::int64_t, std::int64_t>> starts;
  for (std::int64_t i = 0; i < std::min<std::int64_t>(count, static_cast<std::int64_t>(trajectories.size())); ++i) {
    starts.emplace_back(trajectories[static_cast<std::size_t>(i)], i % data.frames());
  }
  torch::NoGradGuard no_grad;
  const torch::Tensor frames = rbd::trainer::load_frames(data, starts, 1, torch::Device(torch::kCPU)).squeeze(1);
  const torch::Tensor R_torch = model.encode(frames).contiguous();
  const torch::Tensor img_torch = model.decode(R_torch).contiguous();
  std::vector<float> buf0(rt.model.decoder.buffer_elements[0]), buf1(rt.model.decoder.buffer_elements[1]);
  Check c;
  for (std::size_t k = 0; k < starts.size(); ++k) {
    rbd::Mat3 R{};
    const auto [traj, t] = starts[k];
    if (rt.predictor.encode(data.image(traj, t), static_cast<std::size_t>(data.image_bytes()), &R) != rbd::Status::kOk) {
      throw std::runtime_error("the flight runtime refused to encode a frame of the dataset");
    }
    const auto kk = static_cast<std::int64_t>(k);
    for (int r = 0; r < 3; ++r)
      for (int col = 0; col < 3; ++col) {
        c.max_R = std::max(c.max_R, std::fabs(static_cast<double>(R.m[r][col]) - R_torch[kk][r][col].item<double>()));
      }
    for (int col = 0; col < 2; ++col)
      for (int r = 0; r < 3; ++r) buf0[static_cast<std::size_t>(3 * col + r)] = R_torch[kk][r][col].item<float>();
    void* const buffers[2] = {buf0.data(), buf1.data()};
    const void* out = nullptr;
    if (rbd::run_network(rt.model, rbd::NetworkId::kDecoder, buffers, &out) != rbd::Status::kOk) {
      throw std::runtime_error("the flight runtime refused to decode an attitude");
    }
    const float* y = static_cast<const float*>(out);
    const torch::Tensor ref = img_torch[kk].flatten().contiguous();
    for (std::int64_t i = 0; i < ref.numel(); ++i) {
      c.max_img = std::max(c.max_img, std::fabs(static_cast<double>(y[i]) - static_cast<double>(ref.data_ptr<float>()[i])));
    }
    ++c.frames;
  }
  return c;
}

json run_config(const std::string& data_dir, const rbd::trainer::Dataset& data, const rbd::exporter::ModelSpec& spec,
                std::int64_t width, const std::string& model_path, std::size_t bytes) {
  return {{"format", "rbd-run"},
          {"version", 1},
          {"data", fs::absolute(data_dir).lexically_normal().string()},
          {"dataset", rbd::trainer::dataset_record(data.meta())},
          {"model", "so3"},
          {"seq_len", 10},
          {"seed", 0},
          {"substeps", spec.substeps},
          {"encoder_width", width},
          {"diagnostic", ""},
          {"init_from", nullptr},
          {"imported_from",
           {{"model", fs::absolute(model_path).lexically_normal().string()},
            {"bytes", bytes},
            {"body", spec.body},
            {"run", spec.run},
            {"checkpoint", spec.checkpoint},
            {"dataset_hash", spec.dataset_hash},
            {"note", "networks and J of a float32 model file (rbd-import): BatchNorms folded into the next layer, "
                     "identity in eval mode; no optimiser state, so rbd-train --resume is refused"}}}};
}

void write_checkpoint(const std::string& path, rbd::trainer::SequenceModel& model) {
  torch::serialize::OutputArchive archive, model_archive;
  model.save(model_archive);
  archive.write("model", model_archive);
  archive.write("imported", torch::tensor(1, torch::kInt64));
  std::ostringstream out;
  archive.save_to(out);
  rbd::host::write_file_atomic(path, out.str());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Import a float32 model file into an rbd-run directory: the file's encoder, decoder and J in the trainer's\n"
      "so3 model (each BatchNorm the identity, its folded weights in the next layer), config.json, split.json and\n"
      "checkpoint_last.pt = checkpoint_best.pt. rbd-eval, rbd-baseline --from and rbd-train --init-from read it.\n"
      "The import is checked against the file in the flight runtime's float32 kernels on dataset frames."};
  std::string model_path, data_dir, split_file, out;
  int threads = 1;
  std::int64_t check_frames = 200;
  double tolerance = 1e-4;
  app.add_option("--model", model_path, "float32 model file (.f32.rbdm)")->required()->check(CLI::ExistingFile);
  app.add_option("--data", data_dir, "the dataset the model was trained on")->required()->check(CLI::ExistingDirectory);
  app.add_option("--split-file", split_file, "split.json to use; default: the trainer's default split (seed 0)")
      ->check(CLI::ExistingFile);
  app.add_option("--out", out, "run directory to write (must not hold a run)")->required();
  app.add_option("--check-frames", check_frames, "test frames the import is checked on")->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app.add_option("--tolerance", tolerance, "largest difference allowed in R's entries and in decoded pixels ([0, 1])")
      ->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--threads", threads, "LibTorch threads")->check(CLI::Range(1, 256))->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    torch::set_num_threads(threads);
    if (fs::exists(out + "/config.json")) throw std::runtime_error(out + " holds a run already");
    const std::string f32 = read_file(model_path);
    const rbd::exporter::ModelSpec spec = rbd::exporter::spec_from_f32_model(f32);
    const rbd::trainer::Dataset data(data_dir);
    if (static_cast<std::int64_t>(spec.image_height) != data.meta().height ||
        static_cast<std::int64_t>(spec.image_width) != data.meta().width) {
      throw std::runtime_error(data_dir + ": its images are not the model's size");
    }
    if (std::fabs(spec.dt - data.meta().dt) > 1e-6 * data.meta().dt) {
      throw std::runtime_error(data_dir + ": its dt differs from the model's (" + std::to_string(spec.dt) + " s)");
    }
    rbd::exporter::warn_unless_recorded_dataset("rbd-import", data_dir, spec);
    const rbd::trainer::Split split = rbd::exporter::split_or_default(data, split_file);
    const std::int64_t width = rbd::exporter::trainer_encoder_width(spec);
    auto model = rbd::trainer::make_model(rbd::trainer::ModelKind::kSo3, data.meta().dt, spec.substeps, width);
    rbd::exporter::load_spec_into(spec, *model);
    model->eval();
    const Check check = check_against_runtime(*model, f32, data, split.test, check_frames);
    std::printf("rbd-import: LibTorch against the flight runtime's float32 on %lld test frames: max |R| difference %.3g, "
                "max decoded pixel difference %.3g\n",
                static_cast<long long>(check.frames), check.max_R, check.max_img);
    if (!(check.max_R <= tolerance) || !(check.max_img <= tolerance)) {
      throw std::runtime_error("the imported model differs from the file by more than --tolerance " + std::to_string(tolerance));
    }
    fs::create_directories(out);
    json config = run_config(data_dir, data, spec, width, model_path, f32.size());
    config["import_check"] = {{"frames", check.frames}, {"max_R_difference", check.max_R}, {"max_pixel_difference", check.max_img}};
    write_checkpoint(out + "/checkpoint_last.pt", *model);
    write_checkpoint(out + "/checkpoint_best.pt", *model);
    rbd::host::write_file_atomic(out + "/split.json", rbd::trainer::split_to_json(split).dump(2) + "\n");
    rbd::host::write_file_atomic(out + "/config.json", config.dump(2) + "\n");
    std::printf("rbd-import: wrote %s (config.json, split.json, checkpoint_last.pt, checkpoint_best.pt)\n", out.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-import: %s\n", e.what());
    return 1;
  }
}
