#include "baseline.h"

#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

#include "atomic_output.h"
#include "dataset.h"
#include "learning_curve.h"
#include "models.h"
#include "progress.h"
#include "run_io.h"

namespace rbd::trainer {
namespace fs = std::filesystem;
using nlohmann::json;
using torch::Tensor;

namespace {

void check_options(const BaselineOptions& o) {
  if (o.source_run.empty()) throw std::runtime_error("--from is required (an so3 run directory)");
  if (o.out_dir.empty()) throw std::runtime_error("--out is required");
  if (o.model != "lstm" && o.model != "node") throw std::runtime_error("--model must be lstm or node, got '" + o.model + "'");
  if (o.source_checkpoint != "best" && o.source_checkpoint != "last") throw std::runtime_error("--checkpoint must be best or last");
  if (o.observe < 3) throw std::runtime_error("--observe must be >= 3 frames");
  if (o.horizon < 1) throw std::runtime_error("--horizon must be >= 1");
  if (!(o.minutes > 0.0)) throw std::runtime_error("--minutes must be > 0");
  if (o.batch < 1) throw std::runtime_error("--batch must be >= 1");
  if (o.max_steps < 0) throw std::runtime_error("--max-steps must be >= 0");
  if (!(o.lr > 0.0)) throw std::runtime_error("--lr must be > 0");
  if (o.w_latent < 0.0 || o.w_dyn < 0.0 || o.w_latent + o.w_dyn <= 0.0) {
    throw std::runtime_error("--w-latent and --w-dyn must be >= 0 and not both 0");
  }
  if (!(o.curve_minutes > 0.0)) throw std::runtime_error("--curve-minutes must be > 0");
}

// The source run's config, refused unless it is a normal so3 run.
RunConfig source_config(const BaselineOptions& o) {
  const RunConfig source = read_run_config(o.source_run);
  if (source.model != ModelKind::kSo3) {
    throw std::runtime_error("--from " + o.source_run + ": a " + model_kind_name(source.model) + " run, not an so3 run");
  }
  const std::string diagnostic = source.json.value("diagnostic", std::string());
  const json init = source.json.value("init_from", json());
  const std::string inherited = init.is_object() ? init.value("source_diagnostic", std::string()) : std::string();
  if (!diagnostic.empty() || !inherited.empty()) {
    throw std::runtime_error("--from " + o.source_run + ": a diagnostic run (" + (diagnostic.empty() ? inherited : diagnostic) +
                             "): its encoder saw the true attitudes");
  }
  return source;
}

json make_config(const BaselineOptions& o, const RunConfig& source) {
  const std::string source_abs = fs::absolute(o.source_run).lexically_normal().string();
  return {{"format", "rbd-run"},
          {"version", 1},
          {"model", o.model},
          {"data", source.data_dir},
          {"dataset", source.json.at("dataset")},
          {"substeps", source.substeps},
          {"encoder_width", source.encoder_width},
          {"seq_len", o.observe + o.horizon},
          {"seed", o.seed},
          {"diagnostic", ""},
          {"init_from", {{"run", source_abs}, {"source_diagnostic", ""}, {"source_data", source.data_dir}}},
          {"baseline",
           {{"source_run", source_abs},
            {"source_checkpoint", o.source_checkpoint},
            {"held", "the source's encoder and decoder (weights and BatchNorm statistics), in eval mode"},
            {"observe", o.observe},
            {"horizon", o.horizon},
            {"batch", o.batch},
            {"lr", o.lr},
            {"grad_clip", o.grad_clip},
            {"w_latent", o.w_latent},
            {"w_dyn", o.w_dyn},
            {"best_checkpoint_metric", "validation loss (the training loss on every validation trajectory from frame 0)"}}}};
}

// Copies the source's encoder.* and decoder.* parameters and buffers into
// `model` and stops their gradients.
void take_encoder_and_decoder(SequenceModel& source, SequenceModel& model) {
  const auto held = [](const std::string& name) { return name.rfind("encoder.", 0) == 0 || name.rfind("decoder.", 0) == 0; };
  torch::NoGradGuard no_grad;
  auto source_params = source.named_parameters(true);
  auto source_buffers = source.named_buffers(true);
  std::int64_t copied = 0;
  for (auto& p : model.named_parameters(true)) {
    if (!held(p.key())) continue;
    const Tensor* from = source_params.find(p.key());
    if (from == nullptr || !from->sizes().equals(p.value().sizes())) throw std::runtime_error("source run: no matching " + p.key());
    p.value().copy_(*from);
    p.value().set_requires_grad(false);
    ++copied;
  }
  for (auto& b : model.named_buffers(true)) {
    if (!held(b.key())) continue;
    const Tensor* from = source_buffers.find(b.key());
    if (from == nullptr) throw std::runtime_error("source run: no matching buffer " + b.key());
    b.value().copy_(*from);
  }
  if (copied == 0) throw std::runtime_error("source run: no encoder or decoder parameters");
}

// Every frame of the trajectories, encoded: (T, frames, 3, 3).
Tensor encode_trajectories(SequenceModel& model, const Dataset& data, const std::vector<std::int64_t>& trajectories,
                           const torch::Device& device) {
  torch::NoGradGuard no_grad;
  const std::int64_t F = data.frames();
  std::vector<Tensor> parts;
  for (std::size_t i0 = 0; i0 < trajectories.size(); i0 += 8) {
    std::vector<std::pair<std::int64_t, std::int64_t>> starts;
    for (std::size_t i = i0; i < std::min(trajectories.size(), i0 + 8); ++i) starts.emplace_back(trajectories[i], 0);
    const Tensor frames = load_frames(data, starts, F, device);
    parts.push_back(model.encode(frames.flatten(0, 1)).view({static_cast<std::int64_t>(starts.size()), F, 3, 3}));
  }
  return torch::cat(parts, 0);
}

struct Windows {
  Tensor R;  // (B, N + H, 3, 3) encoded
  std::vector<std::pair<std::int64_t, std::int64_t>> starts;  // (trajectory, t0), for the frames
};

// Step `step`'s windows: seeded by (seed, step), so a resumed run draws the same.
Windows draw_windows(const Tensor& latents, const std::vector<std::int64_t>& trajectories, std::int64_t length,
                     std::int64_t batch, std::uint64_t seed, std::int64_t step) {
  std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + static_cast<std::uint64_t>(step));
  const std::int64_t last_start = latents.size(1) - length;
  std::vector<Tensor> rows;
  Windows w;
  for (std::int64_t b = 0; b < batch; ++b) {
    const auto i = static_cast<std::int64_t>(rng() % trajectories.size());
    const auto t0 = static_cast<std::int64_t>(rng() % static_cast<std::uint64_t>(last_start + 1));
    rows.push_back(latents[i].narrow(0, t0, length));
    w.starts.emplace_back(trajectories[static_cast<std::size_t>(i)], t0);
  }
  w.R = torch::stack(rows, 0);
  return w;
}

struct Losses {
  Tensor latent, dyn, total;
};

Losses baseline_losses(SequenceModel& model, const Dataset& data, const Windows& w, const BaselineOptions& o,
                       const torch::Device& device) {
  const std::int64_t N = o.observe, H = o.horizon;
  const Tensor R_pred = model.predict_observed(w.R.narrow(1, 0, N), H);
  Losses l;
  l.latent = (R_pred - w.R.narrow(1, N, H)).pow(2).sum({2, 3}).mean();
  l.dyn = torch::zeros({}, R_pred.options());
  if (o.w_dyn > 0.0) {
    std::vector<std::pair<std::int64_t, std::int64_t>> targets;
    for (const auto& [k, t0] : w.starts) targets.emplace_back(k, t0 + N);
    const Tensor frames = load_frames(data, targets, H, device);
    l.dyn = (model.decode(R_pred.flatten(0, 1)).view_as(frames) - frames).pow(2).mean();
  }
  l.total = o.w_latent * l.latent + o.w_dyn * l.dyn;
  return l;
}

// The loss on every validation trajectory from frame 0, in chunks of `batch`.
double validation_loss(SequenceModel& model, const Dataset& data, const Tensor& latents,
                       const std::vector<std::int64_t>& trajectories, const BaselineOptions& o, const torch::Device& device) {
  torch::NoGradGuard no_grad;
  double sum = 0.0;
  const std::int64_t T = latents.size(0), L = o.observe + o.horizon;
  for (std::int64_t i0 = 0; i0 < T; i0 += o.batch) {
    const std::int64_t n = std::min(o.batch, T - i0);
    Windows w;
    w.R = latents.narrow(0, i0, n).narrow(1, 0, L);
    for (std::int64_t i = i0; i < i0 + n; ++i) w.starts.emplace_back(trajectories[static_cast<std::size_t>(i)], 0);
    sum += baseline_losses(model, data, w, o, device).total.item<double>() * static_cast<double>(n);
  }
  return sum / static_cast<double>(T);
}

struct Progress {
  std::int64_t steps = 0;
  double train_seconds = 0.0;
  double best_val = INFINITY;
};

void save_checkpoint(const std::string& path, SequenceModel& model, torch::optim::Adam& optimizer, const Progress& p) {
  torch::serialize::OutputArchive archive, model_archive, optimizer_archive;
  model.save(model_archive);
  archive.write("model", model_archive);
  optimizer.save(optimizer_archive);
  archive.write("optimizer", optimizer_archive);
  archive.write("steps", torch::tensor(p.steps, torch::kInt64));
  archive.write("train_seconds", torch::tensor(p.train_seconds, torch::kFloat64));
  archive.write("best_val", torch::tensor(p.best_val, torch::kFloat64));
  std::ostringstream out;
  archive.save_to(out);
  rbd::host::write_file_atomic(path, out.str());
}

Progress load_checkpoint(const std::string& path, SequenceModel& model, torch::optim::Adam& optimizer,
                         const torch::Device& device) {
  if (!fs::exists(path)) throw std::runtime_error(path + ": missing, nothing to resume");
  torch::serialize::InputArchive archive, model_archive, optimizer_archive;
  archive.load_from(path, device);
  archive.read("model", model_archive);
  model.load(model_archive);
  archive.read("optimizer", optimizer_archive);
  optimizer.load(optimizer_archive);
  const auto read = [&](const char* key) {
    Tensor t;
    archive.read(key, t);
    return t.to(torch::kCPU);
  };
  Progress p;
  p.steps = read("steps").item<std::int64_t>();
  p.train_seconds = read("train_seconds").item<double>();
  p.best_val = read("best_val").item<double>();
  return p;
}

// config.json written, or on resume checked against the options.
void prepare_run_directory(const BaselineOptions& o, const json& config) {
  const std::string path = o.out_dir + "/config.json";
  if (o.resume) {
    std::ifstream in(path);
    if (!in) throw std::runtime_error(path + ": missing, nothing to resume");
    const json stored = json::parse(in);
    if (stored.value("baseline", json()) != config.at("baseline") || stored.value("model", std::string()) != o.model) {
      throw std::runtime_error(o.out_dir + ": --resume with other options than the run's (config.json \"baseline\")");
    }
    return;
  }
  if (fs::exists(path)) throw std::runtime_error(o.out_dir + " holds a run already (--resume continues it)");
  fs::create_directories(o.out_dir);
  rbd::host::write_file_atomic(path, config.dump(2) + "\n");
  fs::copy_file(o.source_run + "/split.json", o.out_dir + "/split.json", fs::copy_options::overwrite_existing);
}

}  // namespace

BaselineSummary run_baseline_training(const BaselineOptions& o) {
  check_options(o);
  const torch::Device device = parse_device(o.device);
  if (o.threads > 0) torch::set_num_threads(o.threads);
  const RunConfig source = source_config(o);
  const Dataset data(source.data_dir);
  if (o.observe + o.horizon > data.frames()) {
    throw std::runtime_error("--observe " + std::to_string(o.observe) + " + --horizon " + std::to_string(o.horizon) +
                             " frames: the dataset's trajectories have " + std::to_string(data.frames()));
  }
  std::ifstream split_in(o.source_run + "/split.json");
  if (!split_in) throw std::runtime_error(o.source_run + "/split.json: missing");
  const Split split = split_from_json(json::parse(split_in));
  if (split.train.empty() || split.val.empty()) throw std::runtime_error(o.source_run + ": its split has no train or val trajectories");
  const json config = make_config(o, source);
  prepare_run_directory(o, config);

  torch::manual_seed(o.seed);
  const std::shared_ptr<SequenceModel> model =
      make_model(parse_model_kind(o.model), source.dt, source.substeps, source.encoder_width);
  {
    const std::shared_ptr<SequenceModel> so3 =
        load_model(source, o.source_run + "/checkpoint_" + o.source_checkpoint + ".pt", device);
    take_encoder_and_decoder(*so3, *model);
  }
  model->to(device);
  model->eval();  // the held encoder's and decoder's BatchNorm; the dynamics have none
  std::vector<Tensor> trained;
  for (const Tensor& p : model->parameters()) {
    if (p.requires_grad()) trained.push_back(p);
  }
  torch::optim::Adam optimizer(trained, torch::optim::AdamOptions(o.lr));
  const std::string last_path = o.out_dir + "/checkpoint_last.pt", best_path = o.out_dir + "/checkpoint_best.pt";
  Progress p;
  // Ground truth enters the learning curve only (learning_curve.h).
  CurveRecorder curves(o.out_dir + "/learning_curve.jsonl", o.curve_minutes,
                       std::make_unique<CurveProbe>(data, curve_subset(split.val, o.curve_trajectories),
                                                    std::min<std::int64_t>(30, data.frames() - 2), device));
  if (o.resume) {
    p = load_checkpoint(last_path, *model, optimizer, device);
    curves.keep_up_to(p.steps * o.batch);
    curves.set_last(p.train_seconds, p.steps * o.batch);
  }

  std::fprintf(stderr, "rbd-baseline: encoding %zu training and %zu validation trajectories with the source's encoder\n",
               split.train.size(), split.val.size());
  const Tensor train_latents = encode_trajectories(*model, data, split.train, device);
  const Tensor val_latents = encode_trajectories(*model, data, split.val, device);
  const std::int64_t L = o.observe + o.horizon;

  const auto checkpoint_and_curve = [&](double train_loss) {
    const double val = validation_loss(*model, data, val_latents, split.val, o, device);
    if (val < p.best_val) {
      p.best_val = val;
      save_checkpoint(best_path, *model, optimizer, p);
    }
    save_checkpoint(last_path, *model, optimizer, p);
    curves.record(model.get(), nullptr,
                  {{"minutes", p.train_seconds / 60.0}, {"windows_seen", p.steps * o.batch}, {"steps", p.steps},
                   {"loss_train", train_loss}, {"loss_val", val}, {"best_val", p.best_val}});
  };

  rbd::host::ProgressBar bar("rbd-baseline " + o.model, static_cast<std::int64_t>(std::ceil(o.minutes * 60.0)));
  double running = 0.0;
  std::int64_t running_n = 0;
  while (p.train_seconds < o.minutes * 60.0 && (o.max_steps == 0 || p.steps < o.max_steps)) {
    const auto t0 = std::chrono::steady_clock::now();
    const Windows w = draw_windows(train_latents, split.train, L, o.batch, o.seed, p.steps);
    const Losses l = baseline_losses(*model, data, w, o, device);
    optimizer.zero_grad();
    l.total.backward();
    torch::nn::utils::clip_grad_norm_(trained, o.grad_clip);
    optimizer.step();
    ++p.steps;
    p.train_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    running += l.total.item<double>();
    ++running_n;
    if (o.progress) {
      char note[64];
      std::snprintf(note, sizeof note, "loss %.4g, step %lld", running / static_cast<double>(running_n),
                    static_cast<long long>(p.steps));
      bar.update(std::min<std::int64_t>(static_cast<std::int64_t>(p.train_seconds), static_cast<std::int64_t>(std::ceil(o.minutes * 60.0))), note);
    }
    if (curves.due(p.train_seconds)) {
      checkpoint_and_curve(running / static_cast<double>(running_n));
      running = 0.0;
      running_n = 0;
    }
  }
  if (running_n > 0 || !fs::exists(last_path)) checkpoint_and_curve(running_n > 0 ? running / static_cast<double>(running_n) : NAN);
  if (o.progress) bar.finish();
  std::printf("rbd-baseline: %s, %lld steps in %.1f minutes of training; best validation loss %.5g; run in %s\n",
              o.model.c_str(), static_cast<long long>(p.steps), p.train_seconds / 60.0, p.best_val, o.out_dir.c_str());
  return {p.steps, p.train_seconds / 60.0, p.best_val};
}

}  // namespace rbd::trainer
