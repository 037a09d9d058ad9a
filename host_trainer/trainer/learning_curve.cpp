#include "learning_curve.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <stdexcept>

#include "alignment.h"
#include "atomic_output.h"
#include "run_io.h"

namespace rbd::trainer {
using nlohmann::json;
using torch::Tensor;

namespace {

constexpr double kRadToDeg = 57.29577951308232;

double mean_of(const std::vector<double>& v) {
  double s = 0.0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / static_cast<double>(v.size());
}

double median_of(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const std::size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m), v.end());
  const double hi = v[m];
  if (v.size() % 2 == 1) return hi;
  return 0.5 * (hi + *std::max_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(m)));
}

std::vector<double> degrees(const std::vector<double>& rad) {
  std::vector<double> out(rad.size());
  for (std::size_t i = 0; i < rad.size(); ++i) out[i] = rad[i] * kRadToDeg;
  return out;
}

// Pixel MSE x 1e3 of holding frame `last` over the next `horizon` frames.
double hold_mse_x1e3(const Tensor& frames, std::int64_t last, std::int64_t horizon) {
  const Tensor target = frames.narrow(1, last + 1, horizon);
  return 1e3 * (target - frames.select(1, last).unsqueeze(1)).pow(2).mean().item<double>();
}

// Rows [first, first + count) of each trajectory's block of `per_traj`.
std::vector<Eigen::Matrix3d> frames_of(const std::vector<Eigen::Matrix3d>& all, std::int64_t trajectories,
                                       std::int64_t per_traj, std::int64_t first, std::int64_t count) {
  std::vector<Eigen::Matrix3d> out;
  for (std::int64_t b = 0; b < trajectories; ++b)
    for (std::int64_t t = first; t < first + count; ++t) out.push_back(all[static_cast<std::size_t>(b * per_traj + t)]);
  return out;
}

}  // namespace

std::vector<Eigen::Matrix3d> to_matrices(const Tensor& R) {
  const Tensor c = R.detach().to(torch::kCPU).to(torch::kFloat64).reshape({-1, 9}).contiguous();
  std::vector<Eigen::Matrix3d> out(static_cast<std::size_t>(c.size(0)));
  const double* p = c.data_ptr<double>();
  for (std::size_t i = 0; i < out.size(); ++i) {
    for (int r = 0; r < 3; ++r)
      for (int k = 0; k < 3; ++k) out[i](r, k) = p[9 * i + 3 * static_cast<std::size_t>(r) + static_cast<std::size_t>(k)];
  }
  return out;
}

Tensor load_true_attitudes(const Dataset& data, const std::vector<std::pair<std::int64_t, std::int64_t>>& starts,
                           std::int64_t count, const torch::Device& device) {
  const std::int64_t B = static_cast<std::int64_t>(starts.size());
  Tensor R = torch::empty({B, count, 3, 3}, torch::kFloat64);
  double* dst = R.data_ptr<double>();
  for (std::int64_t b = 0; b < B; ++b) {
    const auto [k, t0] = starts[static_cast<std::size_t>(b)];
    if (k < 0 || k >= data.trajectories() || t0 < 0 || t0 + count > data.frames()) {
      throw std::runtime_error("load_true_attitudes: window out of range");
    }
    for (std::int64_t t = 0; t < count; ++t) {
      const Eigen::Matrix3d m = rbd::host::quat_to_matrix_d(data.inertial_q_body(k, t0 + t));
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) *dst++ = m(r, c);
    }
  }
  return R.to(torch::kFloat32).to(device);
}

std::vector<std::int64_t> curve_subset(const std::vector<std::int64_t>& trajectories, std::int64_t max_count) {
  const std::size_t n = trajectories.size();
  const std::size_t m = std::min(n, static_cast<std::size_t>(std::max<std::int64_t>(max_count, 0)));
  std::vector<std::int64_t> out;
  for (std::size_t i = 0; i < m; ++i) out.push_back(trajectories[i * n / m]);
  return out;
}

CurveProbe::CurveProbe(const Dataset& data, const std::vector<std::int64_t>& trajectories, std::int64_t horizon,
                       const torch::Device& device, bool decoder_ceiling)
    : n_traj_(static_cast<std::int64_t>(trajectories.size())),
      horizon_(horizon),
      decoder_ceiling_(decoder_ceiling),
      J_true_(data.meta().J) {
  if (trajectories.empty()) throw std::runtime_error("learning curve: no validation trajectories");
  if (horizon + 2 > data.frames()) {
    throw std::runtime_error("learning curve: horizon " + std::to_string(horizon) + " needs " +
                             std::to_string(horizon + 2) + " frames, the dataset has " + std::to_string(data.frames()));
  }
  // The prediction after a fit needs frames 0 .. kFitObservedFrames + horizon - 1.
  fit_frames_ = kFitObservedFrames + horizon <= data.frames() ? kFitObservedFrames : 0;
  const std::int64_t loaded = std::max(horizon + 2, fit_frames_ + horizon);
  std::vector<std::pair<std::int64_t, std::int64_t>> starts;
  for (std::int64_t k : trajectories) starts.emplace_back(k, 0);
  frames_ = load_frames(data, starts, loaded, device);
  truth_ = load_true_attitudes(data, starts, loaded, torch::Device(torch::kCPU)).to(torch::kFloat64);
  hold_mse_x1e3_ = hold_mse_x1e3(frames_, 1, horizon);
  if (fit_frames_ > 0) hold_fit_mse_x1e3_ = hold_mse_x1e3(frames_, fit_frames_ - 1, horizon);
}

json CurveProbe::measure(SequenceModel* model, HgnModel* hgn) const {
  TORCH_CHECK((model == nullptr) != (hgn == nullptr), "CurveProbe::measure: give exactly one model");
  torch::NoGradGuard no_grad;
  const std::int64_t H = horizon_, n_frames = H + 2, loaded = frames_.size(1);
  const Tensor frames = frames_.narrow(1, 0, n_frames);
  const Tensor target = frames.narrow(1, 2, H);
  json out = {{"horizon", H}, {"hold_mse_x1e3", hold_mse_x1e3_}};
  if (hgn != nullptr) {
    hgn->eval();
    const Tensor rollout = hgn->rollout_frames(frames.select(1, 0), frames.select(1, 1), H + 1).clamp(0.0, 1.0);
    out["pred_mse_x1e3"] = 1e3 * (rollout.narrow(1, 2, H) - target).pow(2).mean().item<double>();
    return out;
  }
  model->eval();
  const std::int64_t B = n_traj_;
  const Tensor R_all = model->encode(frames_.flatten(0, 1)).view({B, loaded, 3, 3});
  const Tensor R_ae = R_all.narrow(1, 0, n_frames);
  const Tensor truth_short = truth_.narrow(1, 0, n_frames);
  const Tensor R_pred = model->predict(R_ae.select(1, 0), R_ae.select(1, 1), H + 1).inertial_R_body.narrow(1, 1, H);
  const Tensor pred = model->decode(R_pred.flatten(0, 1)).clamp(0.0, 1.0).view_as(target);
  const Tensor recon = model->decode(R_ae.flatten(0, 1)).clamp(0.0, 1.0).view_as(frames);
  out["pred_mse_x1e3"] = 1e3 * (pred - target).pow(2).mean().item<double>();
  out["ae_mse_x1e3"] = 1e3 * (recon - frames).pow(2).mean().item<double>();
  if (decoder_ceiling_) {
    const Tensor from_truth = model->decode(truth_short.to(frames.device()).to(torch::kFloat32).flatten(0, 1)).clamp(0.0, 1.0);
    out["decoder_ceiling_mse_x1e3"] = 1e3 * (from_truth.view_as(frames) - frames).pow(2).mean().item<double>();
  }

  // Attitudes: one alignment for the subset, then one per trajectory.
  const std::vector<Eigen::Matrix3d> latent = to_matrices(R_ae), truth = to_matrices(truth_short);
  const rbd::host::AttitudeAlignment global = rbd::host::align_attitudes(latent, truth);
  out["att_enc_mean_deg"] = global.mean_rad * kRadToDeg;
  out["att_enc_median_deg"] = global.median_rad * kRadToDeg;
  Eigen::Matrix3d J_true;
  for (int a = 0; a < 3; ++a)
    for (int c = 0; c < 3; ++c) J_true(a, c) = J_true_[static_cast<std::size_t>(3 * a + c)];
  out["att_enc_sym_median_deg"] = rbd::host::align_attitudes_up_to_symmetry(latent, truth, J_true).median_rad * kRadToDeg;
  std::vector<double> per_traj;
  for (std::int64_t b = 0; b < B; ++b) {
    const auto first = static_cast<std::ptrdiff_t>(b * n_frames), last = first + n_frames;
    const rbd::host::AttitudeAlignment a =
        rbd::host::align_attitudes({latent.begin() + first, latent.begin() + last}, {truth.begin() + first, truth.begin() + last});
    per_traj.insert(per_traj.end(), a.angle_error_rad.begin(), a.angle_error_rad.end());
  }
  out["att_enc_traj_mean_deg"] = mean_of(per_traj) * kRadToDeg;
  out["att_enc_traj_median_deg"] = median_of(per_traj) * kRadToDeg;
  const auto add_prediction = [&](const std::string& prefix, const Tensor& R, const std::vector<Eigen::Matrix3d>& truth_pred) {
    const std::vector<double> err = degrees(rbd::host::aligned_angle_errors(global, to_matrices(R), truth_pred));
    out[prefix + "_mean_deg"] = mean_of(err);
    std::vector<double> last_err;
    for (std::int64_t b = 0; b < B; ++b) last_err.push_back(err[static_cast<std::size_t>(b * H + H - 1)]);
    out[prefix + "_last_deg"] = mean_of(last_err);
  };
  add_prediction("att_pred", R_pred, frames_of(truth, B, n_frames, 2, H));
  if (fit_frames_ > 0) {
    // The same horizon after a state seen over frames 0 .. N-1 (so3: fit_state).
    const std::int64_t N = fit_frames_;
    const Tensor R_fit = model->predict_observed(R_all.narrow(1, 0, N), H);  // frames N .. N+H-1
    add_prediction("att_pred_fit", R_fit, frames_of(to_matrices(truth_), B, loaded, N, H));
    const Tensor pred_fit = model->decode(R_fit.flatten(0, 1).to(frames.dtype())).clamp(0.0, 1.0);
    out["pred_fit_mse_x1e3"] = 1e3 * (pred_fit.view({B, H, 3, frames.size(3), frames.size(4)}) - frames_.narrow(1, N, H)).pow(2).mean().item<double>();
    out["hold_fit_mse_x1e3"] = hold_fit_mse_x1e3_;
    out["fit_observed_frames"] = N;
  }

  const Tensor J = model->inertia();
  if (J.defined()) {
    const Tensor Jc = J.detach().to(torch::kCPU).to(torch::kFloat64).contiguous();
    Eigen::Matrix3d Jl, Jt;
    for (int a = 0; a < 3; ++a)
      for (int c = 0; c < 3; ++c) {
        Jl(a, c) = Jc[a][c].item<double>();
        Jt(a, c) = J_true_[static_cast<std::size_t>(3 * a + c)];
      }
    const auto learned = rbd::host::normalized_principal_moments(Jl);
    const auto truth_m = rbd::host::normalized_principal_moments(Jt);
    double worst = 0.0;
    for (std::size_t i = 0; i < 3; ++i) worst = std::max(worst, std::abs(learned[i] - truth_m[i]) / truth_m[i]);
    out["J_m0"] = learned[0];
    out["J_m1"] = learned[1];
    out["J_max_rel_err"] = worst;
  }
  return out;
}

Diagnostic parse_diagnostic(const std::string& name) {
  if (name.empty()) return Diagnostic::kNone;
  if (name == "supervised-encoder") return Diagnostic::kSupervisedEncoder;
  if (name == "supervised-decoder") return Diagnostic::kSupervisedDecoder;
  if (name == "true-inertia") return Diagnostic::kTrueInertia;
  throw std::runtime_error("--diagnostic must be supervised-encoder, supervised-decoder or true-inertia, got '" + name +
                           "'");
}

bool diagnostic_reads_attitudes(Diagnostic mode) {
  return mode == Diagnostic::kSupervisedEncoder || mode == Diagnostic::kSupervisedDecoder;
}

LossTerms diagnostic_losses(SequenceModel& model, const Tensor& windows, const Tensor& true_R, Diagnostic mode) {
  TORCH_CHECK(diagnostic_reads_attitudes(mode), "diagnostic_losses: not a supervised diagnostic");
  const Tensor frames = windows.flatten(0, 1);
  const Tensor R = true_R.flatten(0, 1);
  LossTerms t;
  const Tensor zero = torch::zeros({}, windows.options());
  t.ae = t.dyn = t.latent_r = t.latent_pi = t.spread = t.rotate = t.consensus = t.conservation = t.fit = t.chart = t.recon = t.kl = zero;
  if (mode == Diagnostic::kSupervisedEncoder) {
    t.total = (model.encode(frames) - R).pow(2).sum({-2, -1}).mean();
  } else {
    t.ae = (model.decode(R) - frames).pow(2).mean();
    t.total = t.ae;
  }
  t.latent_r = mode == Diagnostic::kSupervisedEncoder ? t.total : zero;
  return t;
}

CurveRecorder::CurveRecorder(std::string path, double every_minutes, std::unique_ptr<CurveProbe> probe)
    : path_(std::move(path)), every_minutes_(every_minutes), probe_(std::move(probe)) {}

void keep_jsonl_lines_up_to(const std::string& path, const char* key, std::int64_t last) {
  std::ifstream in(path);
  if (!in) return;
  std::string line, kept;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    try {
      if (json::parse(line).at(key).get<std::int64_t>() <= last) kept += line + "\n";
    } catch (const std::exception&) {
      // A torn last line from an interrupted write: dropped.
    }
  }
  rbd::host::write_file_atomic(path, kept);
}

void CurveRecorder::keep_up_to(std::int64_t windows_seen) const { keep_jsonl_lines_up_to(path_, "windows_seen", windows_seen); }

bool CurveRecorder::due(double train_seconds) const {
  return enabled() && (last_seconds_ < 0.0 || train_seconds - last_seconds_ >= 60.0 * every_minutes_);
}

json CurveRecorder::record(SequenceModel* model, HgnModel* hgn, const json& position) {
  json line = position;
  line.update(probe_->measure(model, hgn));
  last_seconds_ = position.at("minutes").get<double>() * 60.0;
  last_windows_ = position.at("windows_seen").get<std::int64_t>();
  std::ofstream out(path_, std::ios::app);
  out << line.dump() << "\n";
  out.flush();
  if (!out) throw std::runtime_error(path_ + ": write failed");
  return line;
}

}  // namespace rbd::trainer
