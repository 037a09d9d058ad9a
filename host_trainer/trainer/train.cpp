#include "train.h"

#include <torch/torch.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "atomic_output.h"
#include "dataset.h"
#include "distributed.h"
#include "hgn.h"
#include "learning_curve.h"
#include "model_inertia.h"
#include "models.h"
#include "progress.h"
#include "run_io.h"
#include "schedule.h"
#include "so3_torch.h"

namespace rbd::trainer {
namespace fs = std::filesystem;
using nlohmann::json;
using torch::Tensor;

// ------------------------------------------------------------ shared run I/O

torch::Device parse_device(const std::string& name) {
  if (name == "cpu") return torch::Device(torch::kCPU);
  if (name == "cuda") {
    if (!torch::cuda::is_available()) {
      throw std::runtime_error(
          "--device cuda: not available (this LibTorch build has no CUDA support, or no GPU is visible); "
          "docs/training.md says how to build with a CUDA LibTorch");
    }
    return torch::Device(torch::kCUDA);
  }
  throw std::runtime_error("--device must be cpu or cuda, got '" + name + "'");
}

RunConfig read_run_config(const std::string& run_dir) {
  const std::string path = run_dir + "/config.json";
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": missing (not a run directory written by rbd-train?)");
  RunConfig c;
  try {
    c.json = json::parse(in);
    if (c.json.value("format", std::string()) != "rbd-run") throw std::runtime_error("\"format\" is not \"rbd-run\"");
    c.model = parse_model_kind(c.json.at("model").get<std::string>());
    c.dt = c.json.at("dataset").at("dt").get<double>();
    c.substeps = c.json.at("substeps").get<std::int64_t>();
    c.encoder_width = c.json.value("encoder_width", std::int64_t{1});
    c.seq_len = c.json.at("seq_len").get<std::int64_t>();
    c.data_dir = c.json.at("data").get<std::string>();
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": " + e.what());
  }
  return c;
}

namespace {

void load_weights(torch::nn::Module& model, const std::string& checkpoint_path, const torch::Device& device) {
  if (!fs::exists(checkpoint_path)) throw std::runtime_error(checkpoint_path + ": missing checkpoint");
  torch::serialize::InputArchive archive;
  archive.load_from(checkpoint_path, device);
  torch::serialize::InputArchive model_archive;
  archive.read("model", model_archive);
  model.load(model_archive);
  model.to(device);
}

}  // namespace

std::shared_ptr<SequenceModel> load_model(const RunConfig& config, const std::string& checkpoint_path,
                                          const torch::Device& device) {
  if (config.model == ModelKind::kHgn) {
    throw std::runtime_error(checkpoint_path + ": an hgn run has no SO(3) encoder/decoder (load it as an HgnModel)");
  }
  auto model = make_model(config.model, config.dt, config.substeps, config.encoder_width);
  load_weights(*model, checkpoint_path, device);
  return model;
}

std::shared_ptr<HgnModel> load_hgn_model(const RunConfig& config, const std::string& checkpoint_path,
                                         const torch::Device& device) {
  if (config.model != ModelKind::kHgn) {
    throw std::runtime_error(checkpoint_path + ": not an hgn run (model " + model_kind_name(config.model) + ")");
  }
  auto model = std::make_shared<HgnModel>(config.dt, config.substeps);
  load_weights(*model, checkpoint_path, device);
  return model;
}

Tensor load_frames(const Dataset& data, const std::vector<std::pair<std::int64_t, std::int64_t>>& starts,
                   std::int64_t count, const torch::Device& device) {
  const std::int64_t B = static_cast<std::int64_t>(starts.size());
  const std::int64_t H = data.meta().height, W = data.meta().width;
  const std::int64_t bytes = data.image_bytes();
  Tensor raw = torch::empty({B, count, H, W, 3}, torch::kUInt8);
  std::uint8_t* dst = raw.data_ptr<std::uint8_t>();
  for (std::int64_t b = 0; b < B; ++b) {
    const auto [k, t0] = starts[static_cast<std::size_t>(b)];
    if (k < 0 || k >= data.trajectories() || t0 < 0 || t0 + count > data.frames()) {
      throw std::runtime_error("load_frames: window out of range");
    }
    // Frames of one trajectory are contiguous in images.npy.
    std::memcpy(dst + b * count * bytes, data.image(k, t0), static_cast<std::size_t>(count * bytes));
  }
  return raw.permute({0, 1, 4, 2, 3}).to(device).to(torch::kFloat32).div_(255.0).contiguous();
}

// ------------------------------------------------------------ training

namespace {

using Window = std::pair<std::int64_t, std::int64_t>;  // (trajectory, first frame)

LossWeights preset_weights(const std::string& preset) {
  if (preset == "all") return {1.0, 1.0, 1.0, 1.0};
  if (preset == "dyn") return {0.0, 1.0, 0.0, 0.0};
  if (preset == "dyn-ae") return {1.0, 1.0, 0.0, 0.0};
  if (preset == "dyn-latent") return {0.0, 1.0, 1.0, 1.0};
  throw std::runtime_error("--loss-preset must be all, dyn, dyn-ae or dyn-latent, got '" + preset + "'");
}

// Sums of total, ae, dyn, latent_r, latent_pi, recon, kl, spread, rotate,
// consensus, conservation, fit, chart (in this order).
constexpr int kTerms = 13;

struct Accumulator {
  double sums[kTerms] = {};
  double count = 0;
  void add(const LossTerms& t, double n) {
    const Tensor v = torch::stack({t.total, t.ae, t.dyn, t.latent_r, t.latent_pi, t.recon, t.kl, t.spread, t.rotate, t.consensus, t.conservation, t.fit, t.chart})
                         .detach().to(torch::kCPU).to(torch::kFloat64);
    for (int i = 0; i < kTerms; ++i) sums[i] += n * v[i].item<double>();
    count += n;
  }
  void add(const Accumulator& other) {
    for (int i = 0; i < kTerms; ++i) sums[i] += other.sums[i];
    count += other.count;
  }
  // Sums over the ranks of a process group.
  void all_reduce(ProcessGroup& group) {
    if (!group.distributed()) return;
    std::vector<double> values(sums, sums + kTerms);
    values.push_back(count);
    Tensor v = torch::tensor(values, torch::kFloat64);
    group.all_reduce_sum(v);
    for (int i = 0; i < kTerms; ++i) sums[i] = v[i].item<double>();
    count = v[kTerms].item<double>();
  }
  EpochLosses mean() const {
    const double c = count > 0 ? count : 1.0;
    return {sums[0] / c, sums[1] / c, sums[2] / c, sums[3] / c, sums[4] / c, sums[5] / c, sums[6] / c, sums[7] / c, sums[8] / c,
            sums[9] / c, sums[10] / c, sums[11] / c, sums[12] / c};
  }
};

// hgn has its own loss (hgn.h): its records hold its own terms.
json losses_json(const EpochLosses& l, ModelKind kind) {
  if (kind == ModelKind::kHgn) return {{"total", l.total}, {"recon", l.recon}, {"kl", l.kl}, {"dyn", l.dyn}};
  return {{"total", l.total}, {"ae", l.ae},   {"dyn", l.dyn}, {"latent_r", l.latent_r}, {"latent_pi", l.latent_pi},
          {"spread", l.spread}, {"rotate", l.rotate}, {"consensus", l.consensus},
          {"conservation", l.conservation}, {"fit", l.fit}, {"chart", l.chart}};
}

// The model being trained: so3, lstm or node with the paper's losses
// (compute_losses), or hgn with its own (HgnModel::forward_window).
struct Trainee {
  std::shared_ptr<SequenceModel> sequence;
  std::shared_ptr<HgnModel> hgn;
  Diagnostic diagnostic = Diagnostic::kNone;

  Trainee(ModelKind kind, double dt, std::int64_t substeps, std::int64_t encoder_width, Diagnostic d)
      : diagnostic(d) {
    if (kind == ModelKind::kHgn) {
      hgn = std::make_shared<HgnModel>(dt, substeps);
    } else {
      sequence = make_model(kind, dt, substeps, encoder_width);
    }
  }
  torch::nn::Module& module() { return hgn ? static_cast<torch::nn::Module&>(*hgn) : *sequence; }
  // true_R: the windows' stored attitudes, defined for diagnostic runs only.
  // chart_R: the windows' chart attitudes (--chart), undefined without one.
  // Training skips the decoder terms of weight 0; validation reports every term.
  LossTerms losses(const Tensor& windows, const Tensor& true_R, const LossWeights& w, bool training,
                   const Tensor& chart_R) {
    if (hgn) return hgn->forward_window(windows);
    if (diagnostic_reads_attitudes(diagnostic)) return diagnostic_losses(*sequence, windows, true_R, diagnostic);
    return compute_losses(*sequence, windows, w, /*report_unused=*/!training, chart_R);
  }
};

// rbd-chart's attitudes for --chart: chart.npy holds float64 [w, x, y, z]
// (n, T + 1, 4), one unit quaternion per frame of the dataset, computed from
// the images alone (chart.h). Returned as inertial_R_body (n, T + 1, 3, 3).
Tensor load_chart(const std::string& path, const Dataset& data) {
  const rbd::host::NpyFile file(path);
  if (file.dtype() != rbd::host::NpyDtype::kFloat64) throw std::runtime_error("--chart " + path + ": expected float64");
  file.require_shape({data.trajectories(), data.frames(), 4});
  const Tensor q = torch::from_blob(const_cast<double*>(file.as_float64()), {data.trajectories(), data.frames(), 4},
                                    torch::kFloat64).clone();
  const Tensor norm_error = (q.norm(2, -1) - 1.0).abs();
  if (!torch::isfinite(q).all().item<bool>() || norm_error.max().item<double>() > 1e-6) {
    throw std::runtime_error("--chart " + path + ": not unit quaternions (finite, |q| = 1 within 1e-6)");
  }
  return quat_to_matrix(q).to(torch::kFloat32);
}

// The chart's attitudes for the windows' first `count` frames (B, count, 3, 3);
// undefined without a chart.
Tensor chart_windows(const Tensor& chart, const std::vector<Window>& part, std::int64_t count,
                     const torch::Device& device) {
  if (!chart.defined()) return Tensor();
  std::vector<Tensor> rows;
  for (const auto& [k, t0] : part) rows.push_back(chart[k].narrow(0, t0, count));
  return torch::stack(rows).to(device);
}

// FNV-1a 64 of a file's bytes, in hex: config.json records the chart's, so
// that --resume refuses a chart that changed.
std::string file_fnv1a64(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot read");
  std::uint64_t h = 1469598103934665603ull;
  char buf[1 << 16];
  while (in.read(buf, sizeof buf) || in.gcount() > 0) {
    for (std::streamsize i = 0; i < in.gcount(); ++i) h = (h ^ static_cast<unsigned char>(buf[i])) * 1099511628211ull;
  }
  char hex[32];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

struct Position {
  std::int64_t epoch = 0;           // completed epochs
  std::int64_t batch_in_epoch = 0;  // next batch of epoch `epoch`
  double best_val_dyn = INFINITY;
  Accumulator partial;              // losses of the unfinished epoch so far
  std::int64_t skipped = 0;         // batches of this epoch skipped for a non-finite loss
  std::int64_t windows_seen = 0;    // windows trained, all epochs and ranks
  double train_seconds = 0.0;       // time in training steps, all calls (not validation, not curves)
};

std::string checkpoint_bytes(torch::nn::Module& model, torch::optim::Adam& optimizer, const Position& pos) {
  torch::serialize::OutputArchive archive;
  torch::serialize::OutputArchive model_archive;
  model.save(model_archive);
  archive.write("model", model_archive);
  torch::serialize::OutputArchive optimizer_archive;
  optimizer.save(optimizer_archive);
  archive.write("optimizer", optimizer_archive);
  archive.write("epoch", torch::tensor(pos.epoch, torch::kInt64));
  archive.write("batch_in_epoch", torch::tensor(pos.batch_in_epoch, torch::kInt64));
  archive.write("best_val_dyn", torch::tensor(pos.best_val_dyn, torch::kFloat64));
  std::vector<double> partial(pos.partial.sums, pos.partial.sums + kTerms);
  partial.push_back(pos.partial.count);
  partial.push_back(static_cast<double>(pos.skipped));
  archive.write("partial_epoch_sums", torch::tensor(partial, torch::kFloat64));
  archive.write("windows_seen", torch::tensor(pos.windows_seen, torch::kInt64));
  archive.write("train_seconds", torch::tensor(pos.train_seconds, torch::kFloat64));
  archive.write("torch_cpu_rng_state", torch::globalContext().defaultGenerator(torch::kCPU).get_state());
  std::ostringstream out;
  archive.save_to(out);
  return out.str();
}

Position load_checkpoint(const std::string& path, torch::nn::Module& model, torch::optim::Adam& optimizer,
                         const torch::Device& device) {
  if (!fs::exists(path)) throw std::runtime_error(path + ": missing, nothing to resume");
  torch::serialize::InputArchive archive;
  archive.load_from(path, device);
  torch::serialize::InputArchive model_archive;
  archive.read("model", model_archive);
  model.load(model_archive);
  torch::serialize::InputArchive optimizer_archive;
  archive.read("optimizer", optimizer_archive);
  optimizer.load(optimizer_archive);
  auto read = [&](const char* key) {
    Tensor t;  // undefined: the archive hands over its own tensor
    archive.read(key, t);
    return t.to(torch::kCPU);
  };
  Position pos;
  pos.epoch = read("epoch").item<std::int64_t>();
  pos.batch_in_epoch = read("batch_in_epoch").item<std::int64_t>();
  pos.best_val_dyn = read("best_val_dyn").item<double>();
  // Sums of the terms, the window count and the skipped batches; checkpoints
  // written before recon and kl existed hold 5 sums, before spread and rotate 7,
  // before consensus 9, before conservation 10, before fit 11, before chart 12.
  const Tensor partial = read("partial_epoch_sums");
  const int terms = static_cast<int>(partial.numel()) - 2;
  if (terms != 5 && terms != 7 && terms != 9 && terms != 10 && terms != 11 && terms != 12 &&
      terms != kTerms) throw std::runtime_error(path + ": partial_epoch_sums has an unknown layout (" + std::to_string(terms) + " sums)");
  for (int i = 0; i < terms; ++i) pos.partial.sums[i] = partial[i].item<double>();
  pos.partial.count = partial[terms].item<double>();
  pos.skipped = static_cast<std::int64_t>(partial[terms + 1].item<double>());
  // Checkpoints written before the learning curves have no windows_seen or
  // train_seconds: the curve then counts from the resumed point.
  Tensor windows_seen, train_seconds;  // undefined: the archive hands over its own tensors
  if (archive.try_read("windows_seen", windows_seen)) pos.windows_seen = windows_seen.to(torch::kCPU).item<std::int64_t>();
  if (archive.try_read("train_seconds", train_seconds)) pos.train_seconds = train_seconds.to(torch::kCPU).item<double>();
  at::Generator generator = torch::globalContext().defaultGenerator(torch::kCPU);  // a handle: shares the state
  generator.set_state(read("torch_cpu_rng_state"));
  return pos;
}

// The model's weights from a checkpoint (checkpoint_bytes' "model").
void load_model_weights(const std::string& path, torch::nn::Module& model, const torch::Device& device) {
  if (!fs::exists(path)) throw std::runtime_error("--init-from: " + path + " is missing");
  torch::serialize::InputArchive archive;
  archive.load_from(path, device);
  torch::serialize::InputArchive model_archive;
  archive.read("model", model_archive);
  try {
    model.load(model_archive);
  } catch (const c10::Error& e) {
    throw std::runtime_error("--init-from: " + path + " does not hold this model's weights (" +
                             std::string(e.what_without_backtrace()) + ")");
  }
}

// config.json's "init_from" for --init-from: the source's path, diagnostic
// and data. The source's diagnostic (already inherited, if the source itself
// started from a diagnostic run) carries over, since the weights saw the truth.
struct InitSource {
  json record;            // null without --init-from
  std::string diagnostic;  // the source's effective diagnostic, "" if none
};

InitSource init_source(const TrainOptions& o) {
  if (o.init_from.empty()) return {};
  const RunConfig source = read_run_config(o.init_from);
  if (source.json.value("model", std::string()) != o.model) {
    throw std::runtime_error("--init-from " + o.init_from + ": a " + source.json.value("model", std::string("?")) +
                             " run, not --model " + o.model);
  }
  InitSource s;
  s.diagnostic = source.json.value("diagnostic", std::string());
  s.record = {{"run", fs::absolute(o.init_from).lexically_normal().string()},
              {"source_diagnostic", s.diagnostic},
              {"source_data", source.json.value("data", std::string())}};
  return s;
}

// config.json's "init_inertia_from" for --init-inertia-from: the model
// file's path, hash and J normalised to trace 1 (null without the option).
json init_inertia_record(const TrainOptions& o, const std::array<double, 9>& J) {
  if (o.init_inertia_from.empty()) return json();
  const double trace = J[0] + J[4] + J[8];
  json rows = json::array();
  for (int r = 0; r < 3; ++r) rows.push_back({J[3 * r] / trace, J[3 * r + 1] / trace, J[3 * r + 2] / trace});
  return {{"model", fs::absolute(o.init_inertia_from).lexically_normal().string()},
          {"fnv1a64", file_fnv1a64(o.init_inertia_from)},
          {"J", rows}};
}

// The initial J of --init-inertia-from (checked: so3, not with the true
// inertia diagnostic), or an empty array without the option.
std::array<double, 9> initial_inertia(const TrainOptions& o, ModelKind kind, Diagnostic diagnostic) {
  if (o.init_inertia_from.empty()) return {};
  if (kind != ModelKind::kSo3) throw std::runtime_error("--init-inertia-from: --model so3 only (the others learn no J)");
  if (diagnostic == Diagnostic::kTrueInertia) {
    throw std::runtime_error("--init-inertia-from: not with --diagnostic true-inertia, which fixes J at the truth");
  }
  return model_file_inertia(o.init_inertia_from);
}

// The run's own diagnostic, or, started from a diagnostic run, that one's
// marked as inherited (rbd-export and ./rbd reproduce refuse both).
std::string effective_diagnostic(const TrainOptions& o) {
  if (!o.diagnostic.empty()) return o.diagnostic;
  const std::string inherited = init_source(o).diagnostic;
  return inherited.empty() ? "" : inherited + " (inherited through --init-from)";
}

json make_config_json(const TrainOptions& o, const Dataset& data, const json& loss_weights, const std::string& preset,
                      const std::array<double, 9>& init_inertia) {
  return {{"format", "rbd-run"},
          {"version", 1},
          {"data", fs::absolute(o.data_dir).lexically_normal().string()},
          {"dataset", dataset_record(data.meta())},
          {"model", o.model},
          {"seq_len", o.seq_len},
          {"batch", o.batch},
          {"world_size", o.world_size},
          {"micro_batches", o.micro_batches},
          {"lr", o.lr},
          {"weight_decay", o.weight_decay},
          {"grad_clip", o.grad_clip},
          {"seed", o.seed},
          {"substeps", o.substeps},
          {"encoder_width", o.encoder_width},
          {"loss_preset", preset},
          {"loss_weights", loss_weights},
          {"schedule", o.schedule},
          {"lr_inertia", o.lr_inertia},
          {"diagnostic", effective_diagnostic(o)},
          {"init_from", init_source(o).record},
          {"init_inertia_from", init_inertia_record(o, init_inertia)},
          {"chart", o.chart.empty() ? json()
                                    : json{{"path", fs::absolute(o.chart).lexically_normal().string()},
                                           {"fnv1a64", file_fnv1a64(o.chart)}}},
          {"epochs", o.epochs},
          {"optimizer", "adam"},
          {"best_checkpoint_metric", "val dyn"}};
}

// Keys that define the computation: a resumed run must agree on all of them.
// Runs written before a key existed get its neutral value.
const char* const kFixedKeys[] = {"dataset", "model",  "seq_len",      "batch",      "world_size", "micro_batches",
                                  "lr",      "weight_decay", "grad_clip", "seed",    "substeps",   "loss_weights",
                                  "schedule", "lr_inertia",  "diagnostic", "init_from", "chart", "encoder_width",
                                  "init_inertia_from"};
json fixed_value(const json& config, const char* key) {
  if (!config.contains(key)) {
    if (std::strcmp(key, "world_size") == 0 || std::strcmp(key, "micro_batches") == 0) return 1;
    if (std::strcmp(key, "schedule") == 0 || std::strcmp(key, "diagnostic") == 0) return "";
    if (std::strcmp(key, "lr_inertia") == 0) return 0.0;
    if (std::strcmp(key, "encoder_width") == 0) return 1;
  }
  return config.value(key, json());
}

void append_line(const std::string& path, const std::string& line) {
  std::ofstream out(path, std::ios::app);
  out << line << "\n";
  out.flush();
  if (!out) throw std::runtime_error(path + ": write failed");
}

std::string fmt_hex(std::uint64_t v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

// Validation losses; each rank of the group scores a contiguous share of the
// windows and the sums are added up.
EpochLosses validate(Trainee& model, const Dataset& data, const std::vector<Window>& all_windows,
                     std::int64_t seq_len, std::int64_t batch, const LossWeights& weights,
                     const torch::Device& device, ProcessGroup& group, const Tensor& chart) {
  const std::size_t n = all_windows.size(), W = static_cast<std::size_t>(group.world_size());
  const std::size_t r = static_cast<std::size_t>(group.rank());
  const std::vector<Window> windows(all_windows.begin() + static_cast<std::ptrdiff_t>(n * r / W),
                                    all_windows.begin() + static_cast<std::ptrdiff_t>(n * (r + 1) / W));
  torch::NoGradGuard no_grad;
  model.module().eval();
  Accumulator acc;
  for (std::size_t i = 0; i < windows.size(); i += static_cast<std::size_t>(batch)) {
    const std::vector<Window> part(windows.begin() + static_cast<std::ptrdiff_t>(i),
                                   windows.begin() + static_cast<std::ptrdiff_t>(std::min(windows.size(), i + static_cast<std::size_t>(batch))));
    const Tensor truth =
        diagnostic_reads_attitudes(model.diagnostic) ? load_true_attitudes(data, part, seq_len, device) : Tensor();
    acc.add(model.losses(load_frames(data, part, seq_len, device), truth, weights, false,
                         chart_windows(chart, part, seq_len, device)),
            static_cast<double>(part.size()));
  }
  acc.all_reduce(group);
  return acc.mean();
}

// FNV-1a 64 over the bytes of every parameter and buffer, in order: equal
// hashes mean bitwise equal models (the step log, the ranks' agreement).
std::uint64_t model_hash(torch::nn::Module& model) {
  std::uint64_t h = 1469598103934665603ull;
  auto mix = [&](const Tensor& t) {
    const Tensor c = t.detach().to(torch::kCPU).contiguous();
    const auto* p = static_cast<const unsigned char*>(c.data_ptr());
    for (std::size_t i = 0; i < c.nbytes(); ++i) h = (h ^ p[i]) * 1099511628211ull;
  };
  for (const auto& p : model.parameters()) mix(p);
  for (const auto& b : model.buffers()) mix(b);
  return h;
}

// Sets every rank's buffers (BatchNorm running statistics) to rank 0's, as
// PyTorch's DistributedDataParallel does, so that all ranks hold one model.
void broadcast_buffers(torch::nn::Module& model, ProcessGroup& group) {
  if (!group.distributed()) return;
  for (auto& b : model.buffers()) {
    Tensor c = b.detach().to(torch::kCPU).contiguous();
    group.broadcast(c, 0);
    torch::NoGradGuard no_grad;
    b.copy_(c);
  }
}

// Every rank must start from the same model: compares rank 0's hash.
void check_ranks_agree(torch::nn::Module& model, ProcessGroup& group, const char* what) {
  if (!group.distributed()) return;
  const std::uint64_t mine = model_hash(model);
  Tensor h = torch::tensor({static_cast<std::int64_t>(mine)}, torch::kInt64);
  group.broadcast(h, 0);
  if (static_cast<std::uint64_t>(h.item<std::int64_t>()) != mine) {
    throw std::runtime_error("rank " + std::to_string(group.rank()) + ": " + what +
                             " differs from rank 0's (with --resume, every rank must read the same "
                             "checkpoint_last.pt: a shared --out, or a copy of rank 0's)");
  }
}

// The stages of the run: the --schedule's, or one stage with the preset's
// (or explicit) weights over the whole --seq-len.
std::vector<Stage> run_stages(const TrainOptions& o, ModelKind kind, const LossWeights& base) {
  if (o.schedule.empty()) {
    Stage only;
    only.seq_len = o.seq_len;
    only.weights = {base.ae, base.dyn, base.latent_r, base.latent_pi, base.spread, base.rotate, base.consensus,
                    base.conservation, base.fit, 0.0};
    return {only};
  }
  if (kind == ModelKind::kHgn) throw std::runtime_error("--schedule: hgn has its own loss and takes none");
  if (o.loss_preset.size() || o.w_ae >= 0 || o.w_dyn >= 0 || o.w_latent_r >= 0 || o.w_latent_pi >= 0 || o.w_spread >= 0 ||
      o.w_rotate >= 0 || o.w_consensus >= 0 || o.w_conservation >= 0 || o.w_fit >= 0) {
    throw std::runtime_error("--schedule gives the loss weights of every stage: not with --loss-preset or --w-*");
  }
  std::vector<Stage> stages = parse_schedule(o.schedule, o.seq_len);
  for (const Stage& st : stages) {
    if (kind != ModelKind::kSo3 && (st.weights.latent_r != 0.0 || st.weights.latent_pi != 0.0 || st.weights.consensus != 0.0 ||
                               st.weights.conservation != 0.0 || st.weights.fit != 0.0)) {
      throw std::runtime_error("--schedule: the latent losses need the so3 model");
    }
    if (kind == ModelKind::kLstm && st.frame_stride != 1) {
      throw std::runtime_error("--schedule: the lstm has no time step to stretch (stride must be 1)");
    }
  }
  return stages;
}

LossWeights stage_loss_weights(const Stage& st) {
  LossWeights w;
  w.ae = st.weights.ae;
  w.dyn = st.weights.dyn;
  w.latent_r = st.weights.latent_r;
  w.latent_pi = st.weights.latent_pi;
  w.spread = st.weights.spread;
  w.rotate = st.weights.rotate;
  w.consensus = st.weights.consensus;
  w.conservation = st.weights.conservation;
  w.fit = st.weights.fit;
  w.chart = st.weights.chart;
  w.rollout_frames = st.rollout_frames;
  w.frame_stride = st.frame_stride;
  w.fit_robust_scale = st.fit_robust_scale;
  w.fit_starts = st.fit_starts;
  w.fit_per_motion = st.fit_per_motion;
  w.ae_decoder_only = st.ae_decoder_only;
  return w;
}

// Before each step: every gradient undefined, not zero, so that a parameter
// that no term of the step reaches (the encoder in a decoder stage, J in the
// chart stage) is skipped by Adam. A zero gradient would still move it: Adam
// applies its running moments and the weight decay, whose normalised step is
// about lr per step towards zero (experiments.md E65).
void drop_gradients(std::vector<Tensor>& params) {
  for (auto& p : params) p.mutable_grad() = Tensor();
}

// Training mode for the whole model, then the stage's exception: with
// encoder_eval the encoder's BatchNorm layers normalise with their running
// statistics and leave them as they are.
void set_stage_modes(torch::nn::Module& model, const Stage& st) {
  model.train();
  if (!st.encoder_eval) return;
  for (const auto& child : model.named_children()) {
    if (child.key() == "encoder") {
      child.value()->eval();
      return;
    }
  }
  throw std::runtime_error("--schedule encoder_eval: this model has no encoder");
}

// Adam over every parameter. Group 0 holds the networks; with lr_inertia > 0,
// J's parameters (so3) form the next group with that learning rate; with
// decoder_group, the decoder's parameters form the last one (its rate set per
// stage, the schedule's lr_decoder).
std::unique_ptr<torch::optim::Adam> make_optimizer(torch::nn::Module& model, const TrainOptions& o, bool decoder_group) {
  const auto options = torch::optim::AdamOptions(o.lr).weight_decay(o.weight_decay);
  if (o.lr_inertia <= 0.0 && !decoder_group) return std::make_unique<torch::optim::Adam>(model.parameters(), options);
  std::vector<Tensor> rest, inertia, decoder;
  for (const auto& p : model.named_parameters()) {
    const bool is_inertia = o.lr_inertia > 0.0 && p.key().rfind("inertia.", 0) == 0;
    const bool is_decoder = decoder_group && p.key().rfind("decoder.", 0) == 0;
    (is_inertia ? inertia : is_decoder ? decoder : rest).push_back(p.value());
  }
  if (o.lr_inertia > 0.0 && inertia.empty()) throw std::runtime_error("--lr-inertia: this model has no learned J (so3 only)");
  if (decoder_group && decoder.empty()) throw std::runtime_error("--schedule lr_decoder: this model has no decoder");
  std::vector<torch::optim::OptimizerParamGroup> groups;
  groups.emplace_back(rest, std::make_unique<torch::optim::AdamOptions>(options));
  if (o.lr_inertia > 0.0) {
    groups.emplace_back(inertia,
                        std::make_unique<torch::optim::AdamOptions>(torch::optim::AdamOptions(o.lr_inertia).weight_decay(0.0)));
  }
  if (decoder_group) groups.emplace_back(decoder, std::make_unique<torch::optim::AdamOptions>(options));
  return std::make_unique<torch::optim::Adam>(std::move(groups), options);
}

}  // namespace

TrainSummary run_training(const TrainOptions& o) {
  const auto call_start = std::chrono::steady_clock::now();
  if (o.data_dir.empty()) throw std::runtime_error("--data is required");
  if (o.out_dir.empty()) throw std::runtime_error("--out is required");
  const ModelKind kind = parse_model_kind(o.model);
  if (o.epochs < 1) throw std::runtime_error("--epochs must be >= 1");
  if (o.batch < 1) throw std::runtime_error("--batch must be >= 1");
  if (o.seq_len < 3) throw std::runtime_error("--seq-len must be >= 3 (two given frames and one to predict)");
  if (!(o.lr > 0.0)) throw std::runtime_error("--lr must be > 0");
  if (o.substeps < 1) throw std::runtime_error("--substeps must be >= 1");
  if (o.encoder_width < 1 || o.encoder_width > 4) throw std::runtime_error("--encoder-width must be 1..4");
  if (o.encoder_width != 1 && o.model != "so3") throw std::runtime_error("--encoder-width is for --model so3");
  if (o.max_minutes < 0.0) throw std::runtime_error("--max-minutes must be >= 0");
  if (!(o.checkpoint_minutes >= 0.0)) throw std::runtime_error("--checkpoint-minutes must be >= 0");
  if (o.max_bad_batches < 1) throw std::runtime_error("--max-bad-batches must be >= 1");
  if (o.micro_batches < 1 || o.micro_batches > o.batch) {
    throw std::runtime_error("--micro-batches must be in [1, --batch]");
  }
  if (!(o.lr_inertia >= 0.0)) throw std::runtime_error("--lr-inertia must be >= 0 (0: --lr)");
  if (!(o.curve_minutes >= 0.0)) throw std::runtime_error("--curve-minutes must be >= 0");
  if (o.curve_trajectories < 1) throw std::runtime_error("--curve-trajectories must be >= 1");
  if (o.curve_horizon < 1) throw std::runtime_error("--curve-horizon must be >= 1");
  const Diagnostic diagnostic = parse_diagnostic(o.diagnostic);
  if (diagnostic_reads_attitudes(diagnostic) && (kind == ModelKind::kHgn || !o.schedule.empty())) {
    throw std::runtime_error("--diagnostic " + o.diagnostic +
                             " trains an SO(3) encoder or decoder against the truth: not with --model hgn or --schedule");
  }
  if (diagnostic == Diagnostic::kTrueInertia && kind != ModelKind::kSo3) {
    throw std::runtime_error("--diagnostic true-inertia fixes the so3 model's J: not with --model " + o.model);
  }

  std::string preset;
  LossWeights w;
  json loss_weights;
  if (kind == ModelKind::kHgn) {
    if (!o.loss_preset.empty() || o.w_ae >= 0 || o.w_dyn >= 0 || o.w_latent_r >= 0 || o.w_latent_pi >= 0 ||
        o.w_spread >= 0 || o.w_rotate >= 0 || o.w_consensus >= 0 || o.w_conservation >= 0 || o.w_fit >= 0) {
      throw std::runtime_error("--model hgn has its own loss (reconstruction + beta KL, docs/training.md): "
                               "--loss-preset and --w-* do not apply to it");
    }
    preset = "hgn";
    loss_weights = {{"recon", 1.0}, {"kl", kHgnKlWeight}};
  } else {
    preset = o.loss_preset.empty() ? (kind == ModelKind::kSo3 ? "all" : "dyn-ae") : o.loss_preset;
    w = preset_weights(preset);
    if (o.w_ae >= 0) w.ae = o.w_ae;
    if (o.w_dyn >= 0) w.dyn = o.w_dyn;
    if (o.w_latent_r >= 0) w.latent_r = o.w_latent_r;
    if (o.w_latent_pi >= 0) w.latent_pi = o.w_latent_pi;
    if (o.w_spread >= 0) w.spread = o.w_spread;
    if (o.w_rotate >= 0) w.rotate = o.w_rotate;
    if (o.w_consensus >= 0) w.consensus = o.w_consensus;
    if (o.w_conservation >= 0) w.conservation = o.w_conservation;
    if (o.w_fit >= 0) w.fit = o.w_fit;
    if (kind != ModelKind::kSo3 &&
        (w.latent_r != 0.0 || w.latent_pi != 0.0 || w.consensus != 0.0 || w.conservation != 0.0 || w.fit != 0.0)) {
      throw std::runtime_error("--model " + o.model +
                               ": the latent losses need the so3 model; use --loss-preset dyn or dyn-ae (default)");
    }
    if (!o.schedule.empty()) preset = "schedule";
    if (!(w.ae + w.dyn + w.latent_r + w.latent_pi + w.spread + w.rotate + w.consensus + w.conservation + w.fit > 0.0)) throw std::runtime_error("all loss weights are zero");
    loss_weights = {{"ae", w.ae}, {"dyn", w.dyn}, {"latent_r", w.latent_r}, {"latent_pi", w.latent_pi}};
    // Runs from before the spread and rotate terms stay resumable.
    if (w.spread != 0.0) loss_weights["spread"] = w.spread;
    if (w.rotate != 0.0) loss_weights["rotate"] = w.rotate;
    if (w.consensus != 0.0) loss_weights["consensus"] = w.consensus;
    if (w.conservation != 0.0) loss_weights["conservation"] = w.conservation;
    if (w.fit != 0.0) loss_weights["fit"] = w.fit;
    if (!o.schedule.empty()) loss_weights = "per stage (schedule)";
  }
  const std::vector<Stage> stages = run_stages(o, kind, w);

  const torch::Device device = parse_device(o.device);
  if (o.threads > 0) torch::set_num_threads(o.threads);
  if (o.world_size > 1 && device.is_cuda()) {
    throw std::runtime_error("--world-size > 1 with --device cuda needs NCCL, which this build does not use; "
                             "docs/scale-out.md");
  }
  // Joins the process group first, so that a rank with bad options or data
  // fails before the others wait for it in a collective.
  ProcessGroup group(GroupOptions{o.world_size, o.rank, o.master_addr, o.master_port, o.dist_timeout_seconds});
  const bool writer = group.rank() == 0;  // rank 0 writes the run directory
  const bool progress = o.progress && writer;

  const Dataset data(o.data_dir);
  const DatasetMeta& meta = data.meta();
  if (meta.height != 28 || meta.width != 28) {
    throw std::runtime_error(o.data_dir + ": the encoder takes 28x28 images, the dataset has " +
                             std::to_string(meta.height) + "x" + std::to_string(meta.width));
  }
  if (data.frames() < o.seq_len) {
    throw std::runtime_error("--seq-len " + std::to_string(o.seq_len) + " is longer than the trajectories (" +
                             std::to_string(data.frames()) + " frames)");
  }
  const bool chart_weighted =
      std::any_of(stages.begin(), stages.end(), [](const Stage& st) { return st.weights.chart != 0.0; });
  if (chart_weighted && o.chart.empty()) {
    throw std::runtime_error("--schedule weights the chart term: give the chart with --chart (rbd-chart's chart.npy)");
  }
  if (!o.chart.empty() && !chart_weighted) {
    throw std::runtime_error("--chart is given, but no --schedule stage weights the chart term (chart=W)");
  }
  if (!o.chart.empty() && diagnostic_reads_attitudes(diagnostic)) {
    throw std::runtime_error("--chart: not with --diagnostic " + o.diagnostic);
  }
  const Tensor chart = o.chart.empty() ? Tensor() : load_chart(o.chart, data);

  // Run directory.
  const std::string run = o.out_dir;
  const std::string config_path = run + "/config.json", split_path = run + "/split.json";
  const std::string last_path = run + "/checkpoint_last.pt", best_path = run + "/checkpoint_best.pt";
  const std::string metrics_path = run + "/metrics.jsonl";
  const std::array<double, 9> init_inertia = initial_inertia(o, kind, diagnostic);
  json config = make_config_json(o, data, loss_weights, preset, init_inertia);
  Split split;
  if (o.resume) {
    const RunConfig old = read_run_config(run);
    if (old.json.contains("imported_from")) {
      throw std::runtime_error("--resume " + run + ": a run imported from a model file (rbd-import) has no optimiser state "
                               "to resume; train from it into a new run with --init-from " + run);
    }
    std::string diffs;
    for (const char* key : kFixedKeys) {
      if (fixed_value(old.json, key) != fixed_value(config, key)) {
        diffs += std::string(diffs.empty() ? "" : ", ") + key + " (run: " + fixed_value(old.json, key).dump() +
                 ", now: " + fixed_value(config, key).dump() + ")";
      }
    }
    if (!diffs.empty()) throw std::runtime_error("--resume " + run + ": options differ from the run's: " + diffs);
    std::ifstream in(split_path);
    if (!in) throw std::runtime_error(split_path + ": missing");
    split = split_from_json(json::parse(in));
  } else {
    if (writer && (fs::exists(config_path) || fs::exists(last_path))) {
      throw std::runtime_error(run + ": already holds a run; pass --resume to continue it, or choose another --out");
    }
    split = make_split(meta.n, o.seed);
    if (writer) {
      fs::create_directories(run);
      rbd::host::write_file_atomic(split_path, split_to_json(split).dump(2) + "\n");
    }
  }
  if (writer) rbd::host::write_file_atomic(config_path, config.dump(2) + "\n");

  // Model and optimiser; the initial weights depend on the seed alone.
  torch::manual_seed(o.seed);
  Trainee trainee(kind, meta.dt, o.substeps, o.encoder_width, diagnostic);
  const auto fix_true_inertia = [&] {
    if (diagnostic != Diagnostic::kTrueInertia) return;
    trainee.sequence->fix_inertia(torch::tensor(std::vector<double>(meta.J.begin(), meta.J.end())).view({3, 3}));
  };
  fix_true_inertia();
  torch::nn::Module& model = trainee.module();
  model.to(device);
  const bool decoder_group =
      std::any_of(stages.begin(), stages.end(), [](const Stage& st) { return st.lr_decoder > 0.0; });
  const std::unique_ptr<torch::optim::Adam> optimizer_owner = make_optimizer(model, o, decoder_group);
  torch::optim::Adam& optimizer = *optimizer_owner;
  Position pos;
  // Ground truth enters the learning curve only (learning_curve.h).
  CurveRecorder curves(run + "/learning_curve.jsonl", writer ? o.curve_minutes : 0.0,
                       writer && o.curve_minutes > 0.0
                           ? std::make_unique<CurveProbe>(data, curve_subset(split.val, o.curve_trajectories),
                                                          std::min(o.curve_horizon, data.frames() - 2), device,
                                                          diagnostic == Diagnostic::kSupervisedDecoder)
                           : nullptr);
  if (!o.init_from.empty() && !o.resume) {
    load_model_weights(o.init_from + "/checkpoint_last.pt", model, device);
    fix_true_inertia();
  }
  if (!o.init_inertia_from.empty() && !o.resume) {
    trainee.sequence->set_inertia(torch::tensor(std::vector<double>(init_inertia.begin(), init_inertia.end())).view({3, 3}));
  }
  if (o.resume) {
    pos = load_checkpoint(last_path, model, optimizer, device);
    if (writer) keep_jsonl_lines_up_to(metrics_path, "epoch", pos.epoch);
    if (writer) curves.keep_up_to(pos.windows_seen);
    curves.set_last(pos.train_seconds, pos.windows_seen);
    fix_true_inertia();  // whatever J the checkpoint holds
  }
  check_ranks_agree(model, group, o.resume ? "the resumed model" : "the initial model");

  // Windows: every start in the training trajectories; validation windows do
  // not overlap.
  std::vector<Window> train_windows, val_windows;
  for (std::int64_t k : split.train)
    for (std::int64_t t0 = 0; t0 + o.seq_len <= data.frames(); ++t0) train_windows.emplace_back(k, t0);
  for (std::int64_t k : split.val)
    for (std::int64_t t0 = 0; t0 + o.seq_len <= data.frames(); t0 += o.seq_len) val_windows.emplace_back(k, t0);
  const std::int64_t n_windows = static_cast<std::int64_t>(train_windows.size());
  // One step takes a global batch of batch x world_size windows; rank r
  // trains on its r-th share of batch windows, in micro_batches parts.
  const std::int64_t global_batch = o.batch * group.world_size();
  const std::int64_t n_batches = (n_windows + global_batch - 1) / global_batch;

  if (writer) {
    std::fprintf(stderr,
                 "rbd-train: %s model, %lld train / %lld val / %lld test trajectories, %lld windows of %lld frames, "
                 "%lld batches of %lld per epoch, device %s, %d threads%s\n",
                 o.model.c_str(), static_cast<long long>(split.train.size()), static_cast<long long>(split.val.size()),
                 static_cast<long long>(split.test.size()), static_cast<long long>(n_windows),
                 static_cast<long long>(o.seq_len), static_cast<long long>(n_batches),
                 static_cast<long long>(global_batch), o.device.c_str(), torch::get_num_threads(),
                 group.distributed() ? (" per rank, " + std::to_string(group.world_size()) + " ranks").c_str() : "");
  }
  if (writer && pos.epoch >= o.epochs) {
    std::fprintf(stderr, "rbd-train: %s has finished %lld epochs already (--epochs %lld): nothing to do\n",
                 run.c_str(), static_cast<long long>(pos.epoch), static_cast<long long>(o.epochs));
  }

  TrainSummary summary;
  double total_windows = 0.0, total_train_seconds = 0.0;
  auto time_is_up = [&] {
    if (o.max_minutes <= 0.0) return false;
    const double minutes = std::chrono::duration<double>(std::chrono::steady_clock::now() - call_start).count() / 60.0;
    return minutes >= o.max_minutes;
  };
  auto params = model.parameters();
  auto last_checkpoint_time = std::chrono::steady_clock::now();
  auto write_last_checkpoint = [&] {
    if (!writer) return;
    rbd::host::write_file_atomic(last_path, checkpoint_bytes(model, optimizer, pos));
    last_checkpoint_time = std::chrono::steady_clock::now();
  };
  std::int64_t bad_in_a_row = 0;
  bool stop_requested = false;
  std::string curve_text;  // the last point's figures, on the progress bar
  Accumulator since_curve;  // training losses since the last point
  auto record_curve = [&] {
    if (!curves.enabled()) return;
    const std::size_t stage = stage_index(stages, pos.windows_seen);
    json position = {{"minutes", pos.train_seconds / 60.0},
                     {"windows_seen", pos.windows_seen},
                     {"epoch", pos.epoch},
                     {"batch_in_epoch", pos.batch_in_epoch},
                     {"stage", stage},
                     {"threads", torch::get_num_threads()}};
    if (since_curve.count > 0) {
      const json losses = losses_json(since_curve.mean(), kind);  // kept alive over the loop
      for (const auto& [key, value] : losses.items()) position["loss_" + key] = value;
    }
    since_curve = Accumulator();
    const json line = curves.record(trainee.sequence.get(), trainee.hgn.get(), position);
    model.train();
    curve_text = line.contains("att_enc_median_deg")
                     ? " | att " + fmt("%.1f", line["att_enc_median_deg"].get<double>()) + " deg"
                     : " | pred " + fmt("%.2f", line["pred_mse_x1e3"].get<double>()) + "e-3";
  };
  if (pos.windows_seen == 0 && pos.epoch == 0 && pos.batch_in_epoch == 0) record_curve();  // the start

  while (pos.epoch < o.epochs) {
    std::vector<std::int64_t> order(static_cast<std::size_t>(n_windows));
    for (std::int64_t i = 0; i < n_windows; ++i) order[static_cast<std::size_t>(i)] = i;
    portable_shuffle(order, mix_seed(o.seed, static_cast<std::uint64_t>(pos.epoch) + 1));

    rbd::host::ProgressBar bar("epoch " + std::to_string(pos.epoch + 1) + "/" + std::to_string(o.epochs),
                               n_batches);
    const auto epoch_start = std::chrono::steady_clock::now();
    double epoch_windows = 0.0;
    model.train();
    bool interrupted = false;
    for (std::int64_t b = pos.batch_in_epoch; b < n_batches; ++b) {
      const auto batch_start = std::chrono::steady_clock::now();
      const Stage& stage = stages[stage_index(stages, pos.windows_seen)];
      const LossWeights stage_w = stage_loss_weights(stage);
      set_stage_modes(model, stage);
      // Group 0 holds the networks (and J unless --lr-inertia gave it a
      // group, the decoder unless lr_decoder did: the last group).
      const double stage_lr = stage.lr > 0.0 ? stage.lr : o.lr;
      static_cast<torch::optim::AdamOptions&>(optimizer.param_groups()[0].options()).lr(stage_lr);
      if (decoder_group) {
        static_cast<torch::optim::AdamOptions&>(optimizer.param_groups().back().options())
            .lr(stage.lr_decoder > 0.0 ? stage.lr_decoder : stage_lr);
      }
      const std::int64_t g0 = b * global_batch, g1 = std::min(n_windows, g0 + global_batch);
      const std::int64_t mine0 = std::min(g1, g0 + group.rank() * o.batch), mine1 = std::min(g1, mine0 + o.batch);
      const double n_global = static_cast<double>(g1 - g0);
      const std::int64_t part_size = (o.batch + o.micro_batches - 1) / o.micro_batches;
      drop_gradients(params);
      Accumulator step;
      bool good = true;
      for (std::int64_t p0 = mine0; p0 < mine1 && good; p0 += part_size) {
        std::vector<Window> part;
        for (std::int64_t i = p0; i < std::min(mine1, p0 + part_size); ++i) {
          part.push_back(train_windows[static_cast<std::size_t>(order[static_cast<std::size_t>(i)])]);
        }
        const Tensor frames = load_frames(data, part, stage.seq_len, device);
        const Tensor truth =
            diagnostic_reads_attitudes(diagnostic) ? load_true_attitudes(data, part, stage.seq_len, device) : Tensor();
        const LossTerms terms =
            trainee.losses(frames, truth, stage_w, true, chart_windows(chart, part, stage.seq_len, device));
        good = std::isfinite(terms.total.item<double>());
        if (!good) break;
        // The step's loss is the mean over all its windows, on every rank.
        (terms.total * (static_cast<double>(part.size()) / n_global)).backward();
        step.add(terms, static_cast<double>(part.size()));
      }
      if (group.distributed()) {
        // One all-reduce of every gradient, then one of the step's figures:
        // loss sums, window count, "a rank had a non-finite loss", and rank
        // 0's "time is up", so that every rank takes the same decisions.
        // A parameter no rank's loss reached keeps no gradient (drop_gradients).
        std::vector<Tensor> grads;
        std::vector<float> reached;
        for (auto& p : params) {
          reached.push_back(p.grad().defined() ? 1.0f : 0.0f);
          if (!p.grad().defined()) p.mutable_grad() = torch::zeros_like(p);
          grads.push_back(p.grad().flatten());
        }
        grads.push_back(torch::tensor(reached).to(grads.front().device()));
        Tensor flat = torch::cat(grads).to(torch::kCPU).contiguous();
        group.all_reduce_sum(flat);
        std::int64_t offset = 0;
        for (auto& p : params) {
          const std::int64_t n = p.numel();
          p.mutable_grad().copy_(flat.narrow(0, offset, n).view_as(p));
          offset += n;
        }
        for (std::size_t i = 0; i < params.size(); ++i) {
          if (flat[offset + static_cast<std::int64_t>(i)].item<float>() == 0.0f) params[i].mutable_grad() = Tensor();
        }
        std::vector<double> values(step.sums, step.sums + kTerms);
        values.insert(values.end(), {step.count, good ? 0.0 : 1.0, writer && time_is_up() ? 1.0 : 0.0});
        Tensor figures = torch::tensor(values, torch::kFloat64);
        group.all_reduce_sum(figures);
        for (int i = 0; i < kTerms; ++i) step.sums[i] = figures[i].item<double>();
        step.count = figures[kTerms].item<double>();
        good = figures[kTerms + 1].item<double>() == 0.0;
        stop_requested = figures[kTerms + 2].item<double>() > 0.0;
      } else {
        stop_requested = time_is_up();
      }
      if (good) {
        const double grad_norm = torch::nn::utils::clip_grad_norm_(params, o.grad_clip);
        good = std::isfinite(grad_norm);
        if (good) {
          optimizer.step();
          pos.partial.add(step);
          since_curve.add(step);
        }
      }
      broadcast_buffers(model, group);
      if (!o.step_log.empty()) {
        append_line(o.step_log, "epoch " + std::to_string(pos.epoch + 1) + " batch " + std::to_string(b + 1) +
                                    (good ? "" : " skipped") + " model fnv1a64:" + fmt_hex(model_hash(model)));
      }
      if (good) {
        bad_in_a_row = 0;
      } else {
        // A rollout that diverged (e.g. an untrained encoder giving nearly
        // opposite frames, |Omega| dt near pi, beyond RK4's stability): the
        // batch is skipped, counted in metrics.jsonl. Many in a row mean the
        // run itself diverged: stop, leaving the last good checkpoints.
        pos.skipped += 1;
        bad_in_a_row += 1;
        if (bad_in_a_row >= o.max_bad_batches) {
          if (progress) bar.finish("stopped: the loss is not finite");
          throw std::runtime_error(
              "training diverged: the loss or its gradient was not finite in " + std::to_string(bad_in_a_row) +
              " consecutive batches (epoch " + std::to_string(pos.epoch + 1) + ", batch " + std::to_string(b + 1) +
              "); nothing of this state was saved, " +
              (fs::exists(last_path) ? last_path + " holds the last good state (--resume continues from it)"
                                     : std::string("no checkpoint had been written yet")) +
              "; try a smaller --lr, a smaller --grad-clip or more --substeps");
        }
      }
      epoch_windows += n_global;
      pos.batch_in_epoch = b + 1;
      pos.windows_seen += g1 - g0;
      pos.train_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - batch_start).count();
      const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - epoch_start).count();
      if (progress) {
        const EpochLosses m = pos.partial.mean();
        const std::string terms =
            kind == ModelKind::kHgn
                ? "recon " + fmt("%.3g", m.recon) + " kl " + fmt("%.3g", m.kl) + " dyn " + fmt("%.3g", m.dyn)
                : "ae " + fmt("%.3g", m.ae) + " dyn " + fmt("%.3g", m.dyn) + " R " + fmt("%.3g", m.latent_r) +
                      " Pi " + fmt("%.3g", m.latent_pi) +
                      (m.consensus != 0.0 ? " cons " + fmt("%.3g", m.consensus) : std::string()) +
                      (m.conservation != 0.0 ? " h,e " + fmt("%.3g", m.conservation) : std::string()) +
                      (m.fit != 0.0 ? " fit " + fmt("%.3g", m.fit) : std::string()) +
                      (m.chart != 0.0 ? " chart " + fmt("%.3g", m.chart) : std::string());
        bar.update(b + 1, "loss " + fmt("%.4g", m.total) + " (" + terms + ") " +
                              fmt("%.1f", epoch_windows / std::max(secs, 1e-9)) + " windows/s" + curve_text);
      }
      if (curves.due(pos.train_seconds)) record_curve();
      if (b + 1 < n_batches && stop_requested) {
        interrupted = true;
        break;
      }
      if (b + 1 < n_batches && bad_in_a_row == 0 &&
          std::chrono::duration<double>(std::chrono::steady_clock::now() - last_checkpoint_time).count() >=
              60.0 * o.checkpoint_minutes) {
        write_last_checkpoint();  // inside the epoch: a killed run loses at most checkpoint_minutes
      }
    }
    const double train_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - epoch_start).count();
    total_windows += epoch_windows;
    total_train_seconds += train_seconds;
    if (interrupted) {
      if (progress) bar.finish("stopped: --max-minutes reached");
      write_last_checkpoint();
      summary.stopped_by_time = true;
      break;
    }
    if (progress) bar.finish();

    if (pos.partial.count == 0) {
      throw std::runtime_error("epoch " + std::to_string(pos.epoch + 1) +
                               ": the loss was not finite in every batch; try a smaller --lr or more --substeps");
    }
    const EpochLosses train_losses = pos.partial.mean();
    const LossWeights val_w = stage_loss_weights(stages[stage_index(stages, pos.windows_seen)]);
    const EpochLosses val_losses = validate(trainee, data, val_windows, o.seq_len, o.batch, val_w, device, group, chart);
    const bool is_best = val_losses.dyn < pos.best_val_dyn;
    const double windows_per_s = epoch_windows / std::max(train_seconds, 1e-9);
    json line = {{"epoch", pos.epoch + 1},
                 {"train", losses_json(train_losses, kind)},
                 {"val", losses_json(val_losses, kind)},
                 {"lr", o.lr},
                 {"windows_per_s", windows_per_s},
                 {"train_seconds", train_seconds},
                 {"best", is_best},
                 {"skipped_batches", pos.skipped},
                 {"threads", torch::get_num_threads()},
                 {"device", o.device}};
    if (kind == ModelKind::kSo3) {
      const Tensor J = trainee.sequence->inertia().detach().to(torch::kCPU).to(torch::kFloat64);
      const Tensor ev = std::get<0>(torch::linalg::eigh(J, "L"));
      line["J_principal_moments"] = {ev[0].item<double>() / ev[2].item<double>(),
                                     ev[1].item<double>() / ev[2].item<double>(), 1.0};
    }
    if (group.distributed()) line["world_size"] = group.world_size();
    if (writer) append_line(metrics_path, line.dump());
    pos.epoch += 1;
    pos.batch_in_epoch = 0;
    pos.partial = Accumulator();
    pos.skipped = 0;
    if (is_best) pos.best_val_dyn = val_losses.dyn;
    if (writer) {
      const std::string bytes = checkpoint_bytes(model, optimizer, pos);
      if (is_best) rbd::host::write_file_atomic(best_path, bytes);
      rbd::host::write_file_atomic(last_path, bytes);
    }
    last_checkpoint_time = std::chrono::steady_clock::now();
    summary.train.push_back(train_losses);
    summary.val.push_back(val_losses);
    if (writer) std::fprintf(stderr,
                 "epoch %lld: train loss %.5g (dyn %.4g) | val loss %.5g (dyn %.4g)%s | %.1f windows/s\n",
                 static_cast<long long>(pos.epoch), train_losses.total, train_losses.dyn, val_losses.total,
                 val_losses.dyn, is_best ? " best" : "", windows_per_s);
    bool stop_after_epoch = writer && time_is_up();
    if (group.distributed()) {
      Tensor flag = torch::tensor({stop_after_epoch ? 1.0 : 0.0}, torch::kFloat64);
      group.broadcast(flag, 0);
      stop_after_epoch = flag.item<double>() > 0.0;
    }
    if (pos.epoch < o.epochs && stop_after_epoch) {
      summary.stopped_by_time = true;
      break;
    }
  }
  if (curves.enabled() && curves.last_windows() != pos.windows_seen) record_curve();  // where this call stopped
  summary.epochs_done = pos.epoch;
  summary.best_val_dyn = pos.best_val_dyn;
  summary.windows_per_second = total_train_seconds > 0 ? total_windows / total_train_seconds : 0.0;
  if (writer && total_windows > 0) {
    std::fprintf(stderr, "rbd-train: %.1f windows/s (%s, %d threads%s)%s; run in %s\n", summary.windows_per_second,
                 o.device.c_str(), torch::get_num_threads(),
                 group.distributed() ? (" x " + std::to_string(group.world_size()) + " ranks").c_str() : "",
                 summary.stopped_by_time ? ", stopped by --max-minutes (continue with --resume)" : "", run.c_str());
  }
  return summary;
}

std::map<std::string, std::vector<float>> read_checkpoint_tensors(const std::string& checkpoint_path) {
  const fs::path run_dir = fs::path(checkpoint_path).parent_path();
  const RunConfig config = read_run_config(run_dir.empty() ? "." : run_dir.string());
  const torch::Device cpu(torch::kCPU);
  std::shared_ptr<torch::nn::Module> model;
  if (config.model == ModelKind::kHgn) {
    model = load_hgn_model(config, checkpoint_path, cpu);
  } else {
    model = load_model(config, checkpoint_path, cpu);
  }
  std::map<std::string, std::vector<float>> out;
  auto put = [&](const std::string& name, const Tensor& t) {
    const Tensor c = t.detach().to(torch::kCPU).to(torch::kFloat32).contiguous();
    out[name] = std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
  };
  for (const auto& p : model->named_parameters()) put(p.key(), p.value());
  for (const auto& b : model->named_buffers()) put(b.key(), b.value());
  return out;
}

}  // namespace rbd::trainer
