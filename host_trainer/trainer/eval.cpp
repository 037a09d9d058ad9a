#include "eval.h"

#include <torch/torch.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include "alignment.h"
#include "atomic_output.h"
#include "dataset.h"
#include "figures.h"
#include "learning_curve.h"
#include "models.h"
#include "progress.h"
#include "rbd/limits.h"
#include "run_io.h"
#include "so3_torch.h"

namespace rbd::trainer {
namespace fs = std::filesystem;
using nlohmann::json;
using torch::Tensor;
using rbd::host::align_attitudes;
using rbd::host::aligned_angle_errors;
using rbd::host::AttitudeAlignment;
using rbd::host::normalized_principal_moments;
using rbd::host::quat_to_matrix_d;

namespace {

std::vector<std::uint8_t> to_rgb8(const Tensor& image) {  // (3, H, W) in [0,1]
  const Tensor c = (image.detach().to(torch::kCPU).clamp(0.0, 1.0) * 255.0).round().to(torch::kUInt8).permute({1, 2, 0}).contiguous();
  return std::vector<std::uint8_t>(c.data_ptr<std::uint8_t>(), c.data_ptr<std::uint8_t>() + c.numel());
}

void mean_std(const std::vector<double>& v, double* mean, double* std_dev) {
  double s = 0.0;
  for (double x : v) s += x;
  *mean = v.empty() ? 0.0 : s / static_cast<double>(v.size());
  double q = 0.0;
  for (double x : v) q += (x - *mean) * (x - *mean);
  *std_dev = v.empty() ? 0.0 : std::sqrt(q / static_cast<double>(v.size()));
}

constexpr double kRadToDeg = 57.29577951308232;

// Per trajectory of the batch: whether its prediction is scored. The flight
// runtime refuses a state that would turn the body more than
// kMaxStepRotation in one RK4 sub-step (kRateOutOfRange, rbd/limits.h:
// typically an encoding that flipped between the two given frames), and
// rbd-score leaves such trajectories out. rbd-eval applies the runtime's
// bound (within_step_rotation) to the learned J and the first predicted
// state (so3; the flow conserves the energy), and leaves out any prediction
// that is not finite (every model).
std::vector<bool> scored_trajectories(const Tensor& pred, const LatentRollout* rollout, const Tensor& J, double h) {
  Tensor keep = torch::isfinite(pred).flatten(1).all(1);
  if (rollout != nullptr && J.defined() && rollout->pi_body.defined()) {
    const Tensor J_inv = torch::inverse(J.detach().to(torch::kFloat64));
    const Tensor pi = rollout->pi_body.select(1, 0).detach().to(torch::kFloat64);  // (B, 3)
    keep = keep & within_step_rotation(pi, J_inv, h, static_cast<double>(rbd::kMaxStepRotation)).to(keep.device());
  }
  const Tensor k = keep.to(torch::kCPU).contiguous();
  std::vector<bool> out(static_cast<std::size_t>(k.size(0)));
  for (std::int64_t b = 0; b < k.size(0); ++b) out[static_cast<std::size_t>(b)] = k[b].item<bool>();
  return out;
}

// The latent rotations of the scored frames N .. N+H-1 (B, H, 3, 3) from the
// encoded frames R_ae (B, N+H, 3, 3): from frames 0 and 1 (N = 2; `rollout`
// gets the rollout, for scored_trajectories), or from the state seen over
// frames 0 .. N-1 (SequenceModel::predict_observed).
Tensor predict_scored(SequenceModel& model, const Tensor& R_ae, std::int64_t N, std::int64_t H, LatentRollout* rollout) {
  if (N == 2) {
    *rollout = model.predict(R_ae.select(1, 0), R_ae.select(1, 1), H + 1);  // t = 1 .. H+1
    return rollout->inertial_R_body.narrow(1, 1, H);
  }
  return model.predict_observed(R_ae.narrow(1, 0, N), H);
}

}  // namespace

EvalReport run_evaluation(const EvalOptions& o) {
  if (o.run_dir.empty()) throw std::runtime_error("--run is required");
  if (o.horizon < 1) throw std::runtime_error("--horizon must be >= 1");
  if (o.batch < 1) throw std::runtime_error("--batch must be >= 1");
  if (o.observed < 2) throw std::runtime_error("--observe must be 2 (two frames) or a number of frames >= 3");
  if (o.checkpoint != "best" && o.checkpoint != "last") throw std::runtime_error("--checkpoint must be best or last");
  const torch::Device device = parse_device(o.device);
  if (o.threads > 0) torch::set_num_threads(o.threads);

  const RunConfig config = read_run_config(o.run_dir);
  const std::string data_dir = o.data_dir.empty() ? config.data_dir : o.data_dir;
  const Dataset data(data_dir);
  const json& run_ds = config.json.at("dataset");
  if (run_ds.at("dt").get<double>() != data.meta().dt || run_ds.value("body", std::string()) != data.meta().body) {
    throw std::runtime_error(data_dir + ": another body or dt than the run's dataset");
  }
  const bool same_dataset =
      run_ds.at("n").get<std::int64_t>() == data.meta().n && run_ds.at("steps").get<std::int64_t>() == data.meta().steps;
  if (!same_dataset && o.split != "all") {
    throw std::runtime_error(data_dir + ": not the dataset the run was trained on (n or steps differ): the run's split "
                             "does not apply to it; score all of its trajectories with --split all");
  }
  const std::int64_t N = o.observed;  // frames seen; t = N .. N+H-1 scored
  const std::int64_t n_frames = o.horizon + N;
  if (n_frames > data.frames()) {
    throw std::runtime_error("--observe " + std::to_string(N) + " and --horizon " + std::to_string(o.horizon) +
                             " need " + std::to_string(n_frames) +
                             " frames per trajectory, the dataset has " + std::to_string(data.frames()));
  }
  std::vector<std::int64_t> trajectories;
  if (o.split == "all") {  // every trajectory: for a dataset no training used
    for (std::int64_t k = 0; k < data.trajectories(); ++k) trajectories.push_back(k);
  } else {
    std::ifstream split_in(o.run_dir + "/split.json");
    if (!split_in) throw std::runtime_error(o.run_dir + "/split.json: missing");
    trajectories = split_part(split_from_json(json::parse(split_in)), o.split);
  }
  if (trajectories.empty()) throw std::runtime_error("split '" + o.split + "' is empty");

  const std::string checkpoint = o.run_dir + "/checkpoint_" + o.checkpoint + ".pt";
  // hgn has no rotation latent: it predicts frames itself, and the scores
  // of the latent space (attitude error, J, the per-frame autoencoder) do
  // not exist for it.
  const bool is_hgn = config.model == ModelKind::kHgn;
  std::shared_ptr<SequenceModel> model;
  std::shared_ptr<HgnModel> hgn;
  if (is_hgn && N != 2) throw std::runtime_error("--observe: an hgn run takes two frames (its encoder reads frames 0 and 1)");
  if (is_hgn) {
    hgn = load_hgn_model(config, checkpoint, device);
    hgn->eval();
  } else {
    model = load_model(config, checkpoint, device);
    model->eval();
  }
  torch::NoGradGuard no_grad;

  const std::int64_t H = o.horizon;
  const double sub_step = data.meta().dt / static_cast<double>(config.json.value("substeps", std::int64_t{1}));
  std::vector<std::int64_t> refused;                             // trajectories left out (scored_trajectories)
  std::vector<double> per_traj;                                  // mean over t of the MSE
  std::vector<std::vector<double>> per_step(static_cast<std::size_t>(H));
  double ae_sum = 0.0, hold_sum = 0.0;
  std::vector<Eigen::Matrix3d> latent_ae, truth_ae, latent_pred, truth_pred;
  std::vector<std::vector<std::vector<std::uint8_t>>> strip(3);
  std::vector<std::int64_t> strip_t;
  {
    strip_t = {N - 2, N - 1};
    const std::int64_t shown = std::min<std::int64_t>(H, 14);
    for (std::int64_t i = 0; i < shown; ++i) strip_t.push_back(N + (shown == 1 ? 0 : i * (H - 1) / (shown - 1)));
  }

  rbd::host::ProgressBar bar("eval " + o.split, static_cast<std::int64_t>(trajectories.size()));
  for (std::size_t i0 = 0; i0 < trajectories.size(); i0 += static_cast<std::size_t>(o.batch)) {
    const std::size_t i1 = std::min(trajectories.size(), i0 + static_cast<std::size_t>(o.batch));
    std::vector<std::pair<std::int64_t, std::int64_t>> starts;
    for (std::size_t i = i0; i < i1; ++i) starts.emplace_back(trajectories[i], 0);
    const std::int64_t B = static_cast<std::int64_t>(starts.size());
    const Tensor frames = load_frames(data, starts, n_frames, device);  // (B, N+H, 3, h, w)
    const Tensor target = frames.narrow(1, N, H);
    Tensor pred;        // frames t = N .. N+H-1 (B, H, 3, 28, 28), clamped to [0,1]
    Tensor third_row;   // strip: autoencoder (t = 0 .. N+H-1), or hgn's decoded t = 0, 1
    hold_sum += (frames.narrow(1, N - 1, 1) - target).pow(2).mean({2, 3, 4}).mean(1).sum().item<double>();
    std::vector<bool> scored;
    if (is_hgn) {
      // The rollout from the posterior mean given frames 0 and 1: t = 0 .. H+1, scored from t = 2.
      const Tensor rollout = hgn->rollout_frames(frames.select(1, 0), frames.select(1, 1), H + 1).clamp(0.0, 1.0);
      pred = rollout.narrow(1, 2, H);
      scored = scored_trajectories(pred, nullptr, Tensor(), sub_step);
      if (i0 == 0) third_row = rollout[0].narrow(0, 0, 2);
    } else {
      const Tensor R_ae = model->encode(frames.flatten(0, 1)).view({B, n_frames, 3, 3});
      LatentRollout rollout;
      const Tensor R_pred = predict_scored(*model, R_ae, N, H, &rollout);
      pred = model->decode(R_pred.flatten(0, 1)).clamp(0.0, 1.0).view({B, H, 3, 28, 28});
      scored = scored_trajectories(pred, N == 2 ? &rollout : nullptr, model->inertia(), sub_step);
      const Tensor recon =
          model->decode(R_ae.narrow(1, N, H).flatten(0, 1)).clamp(0.0, 1.0).view({B, H, 3, 28, 28});
      ae_sum += (recon - target).pow(2).mean({2, 3, 4}).sum().item<double>();
      if (i0 == 0) third_row = model->decode(R_ae[0]);
      // Latent attitudes against the truth.
      const auto ae = to_matrices(R_ae);
      const auto pr = to_matrices(R_pred);
      latent_ae.insert(latent_ae.end(), ae.begin(), ae.end());
      for (std::int64_t b = 0; b < B; ++b) {
        const std::int64_t k = starts[static_cast<std::size_t>(b)].first;
        for (std::int64_t t = 0; t < n_frames; ++t) {
          const Eigen::Matrix3d R = quat_to_matrix_d(data.inertial_q_body(k, t));
          truth_ae.push_back(R);
          if (t >= N && scored[static_cast<std::size_t>(b)]) truth_pred.push_back(R);
        }
        if (scored[static_cast<std::size_t>(b)]) latent_pred.insert(latent_pred.end(), pr.begin() + b * H, pr.begin() + (b + 1) * H);
      }
    }
    const Tensor mse = (pred - target).pow(2).mean({2, 3, 4}).to(torch::kCPU).to(torch::kFloat64).contiguous();
    const double* m = mse.data_ptr<double>();
    for (std::int64_t b = 0; b < B; ++b) {
      if (!scored[static_cast<std::size_t>(b)]) {
        refused.push_back(starts[static_cast<std::size_t>(b)].first);
        continue;
      }
      double s = 0.0;
      for (std::int64_t j = 0; j < H; ++j) {
        s += m[b * H + j];
        per_step[static_cast<std::size_t>(j)].push_back(m[b * H + j]);
      }
      per_traj.push_back(s / static_cast<double>(H));
    }
    if (i0 == 0) {  // image strip of the first trajectory
      for (std::int64_t t : strip_t) {
        strip[0].push_back(to_rgb8(frames[0][t]));
        strip[1].push_back(t >= N ? to_rgb8(pred[0][t - N]) : std::vector<std::uint8_t>());
        strip[2].push_back(t < third_row.size(0) ? to_rgb8(third_row[t]) : std::vector<std::uint8_t>());
      }
    }
    bar.update(static_cast<std::int64_t>(i1));
  }
  bar.finish();
  if (per_traj.empty()) {
    throw std::runtime_error("every trajectory's prediction was left out (its rate is beyond the flight runtime's "
                             "kMaxStepRotation, or it is not finite): nothing to score");
  }

  EvalReport r;
  r.refused = refused;
  r.split = o.split;
  r.horizon = H;
  r.observed = N;
  r.hold_pixel_mse_x1e3_mean = 1e3 * hold_sum / static_cast<double>(trajectories.size());
  r.trajectories = static_cast<std::int64_t>(per_traj.size());
  mean_std(per_traj, &r.pixel_mse_x1e3_mean, &r.pixel_mse_x1e3_std);
  r.pixel_mse_x1e3_mean *= 1e3;
  r.pixel_mse_x1e3_std *= 1e3;
  for (const auto& v : per_step) {
    double mean = 0, sd = 0;
    mean_std(v, &mean, &sd);
    r.per_step_mean_x1e3.push_back(mean * 1e3);
    r.per_step_std_x1e3.push_back(sd * 1e3);
  }
  json autoencoder = nullptr, latent_error = nullptr, moments = nullptr;
  if (!is_hgn) {
    r.has_latent = true;
    r.ae_pixel_mse_x1e3 = 1e3 * ae_sum / static_cast<double>(trajectories.size() * static_cast<std::size_t>(H));
    autoencoder = r.ae_pixel_mse_x1e3;
    const AttitudeAlignment alignment = align_attitudes(latent_ae, truth_ae);
    r.latent_encoder_error_deg_mean = alignment.mean_rad * kRadToDeg;
    r.latent_encoder_error_deg_max = alignment.max_rad * kRadToDeg;
    const std::vector<double> pred_err = aligned_angle_errors(alignment, latent_pred, truth_pred);
    r.latent_prediction_error_deg_mean.assign(static_cast<std::size_t>(H), 0.0);
    for (std::size_t i = 0; i < pred_err.size(); ++i) {
      r.latent_prediction_error_deg_mean[i % static_cast<std::size_t>(H)] +=
          pred_err[i] * kRadToDeg / static_cast<double>(r.trajectories);
    }
    Eigen::Matrix3d J_true;
    for (int a = 0; a < 3; ++a)
      for (int c = 0; c < 3; ++c) J_true(a, c) = data.meta().J[static_cast<std::size_t>(3 * a + c)];
    const AttitudeAlignment up_to_symmetry = rbd::host::align_attitudes_up_to_symmetry(latent_ae, truth_ae, J_true);
    r.latent_encoder_error_deg_median = alignment.median_rad * kRadToDeg;
    r.latent_encoder_error_deg_median_up_to_symmetry = up_to_symmetry.median_rad * kRadToDeg;
    latent_error = {{"encoder", {{"mean", r.latent_encoder_error_deg_mean},
                                 {"median", r.latent_encoder_error_deg_median},
                                 {"max", r.latent_encoder_error_deg_max},
                                 {"median_up_to_symmetry", r.latent_encoder_error_deg_median_up_to_symmetry}}},
                    {"prediction_mean_per_step", r.latent_prediction_error_deg_mean},
                    {"alignment", "latent ~ A truth C^T, least squares over all encoded frames of the split"}};
  }

  const Tensor J_learned = is_hgn ? Tensor() : model->inertia();
  if (J_learned.defined()) {
    r.has_inertia = true;
    const Tensor Jc = J_learned.detach().to(torch::kCPU).to(torch::kFloat64).contiguous();
    Eigen::Matrix3d Jl, Jt;
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b) {
        Jl(a, b) = Jc[a][b].item<double>();
        Jt(a, b) = data.meta().J[static_cast<std::size_t>(3 * a + b)];
      }
    r.learned_moments = normalized_principal_moments(Jl);
    r.true_moments = normalized_principal_moments(Jt);
    for (int i = 0; i < 3; ++i) {
      r.moments_rel_error[static_cast<std::size_t>(i)] =
          std::abs(r.learned_moments[static_cast<std::size_t>(i)] - r.true_moments[static_cast<std::size_t>(i)]) /
          r.true_moments[static_cast<std::size_t>(i)];
      r.moments_max_rel_error = std::max(r.moments_max_rel_error, r.moments_rel_error[static_cast<std::size_t>(i)]);
    }
    moments = {{"learned", r.learned_moments},
               {"true", r.true_moments},
               {"rel_error", r.moments_rel_error},
               {"max_rel_error", r.moments_max_rel_error},
               {"definition", "eigenvalues of J, ascending, divided by the largest"}};
  }

  // Outputs.
  const std::string observed_tag = N == 2 ? std::string() : "-o" + std::to_string(N);
  r.out_dir = o.out_dir.empty() ? o.run_dir + "/eval-" + o.split + observed_tag + "-h" + std::to_string(H) : o.out_dir;
  fs::create_directories(r.out_dir);
  std::vector<int> steps;
  for (std::int64_t j = 0; j < H; ++j) steps.push_back(static_cast<int>(j + N));
  std::ostringstream csv;
  csv << "t,pixel_mse_x1e3_mean,pixel_mse_x1e3_std,latent_prediction_error_deg_mean\n";
  for (std::int64_t j = 0; j < H; ++j) {
    const auto u = static_cast<std::size_t>(j);
    csv << steps[u] << "," << r.per_step_mean_x1e3[u] << "," << r.per_step_std_x1e3[u] << ",";
    if (r.has_latent) {
      csv << r.latent_prediction_error_deg_mean[u] << "\n";
    } else {
      csv << "nan\n";  // no latent attitude (hgn); rbd-plot leaves non-finite points out
    }
  }
  rbd::host::write_file_atomic(r.out_dir + "/per_step.csv", csv.str());
  write_error_plot_png(r.out_dir + "/per_step_mse.png", steps, r.per_step_mean_x1e3, r.per_step_std_x1e3,
                       config.json.at("model").get<std::string>() + " model, " + o.split + " split (" +
                           std::to_string(r.trajectories) + " trajectories): pixel MSE x1e3, mean +- std",
                       "pixel MSE x1e3");
  write_image_strip_png(r.out_dir + "/strip.png", strip, {"truth", "predicted", is_hgn ? "decoded" : "autoenc."}, 28, 28,
                        3);

  json step_json = {{"t", steps}, {"mean", r.per_step_mean_x1e3}, {"std", r.per_step_std_x1e3}};
  json strip_json = strip_t;
  json report = {
      {"split", o.split},
      {"horizon", H},
      {"observed_frames", N},
      {"trajectories", r.trajectories},
      {"trajectories_refused", r.refused},
      {"model", config.json.at("model")},
      {"run", o.run_dir},
      {"checkpoint", o.checkpoint},
      {"data", data_dir},
      {"pixel_mse_x1e3", {{"mean", r.pixel_mse_x1e3_mean}, {"std", r.pixel_mse_x1e3_std}}},
      {"per_step_pixel_mse_x1e3", step_json},
      {"hold_last_seen_pixel_mse_x1e3", r.hold_pixel_mse_x1e3_mean},
      {"autoencoder_pixel_mse_x1e3", autoencoder},
      {"principal_moments", moments},
      {"latent_attitude_error_deg", latent_error},
      {"strip_frames", strip_json},
      {"definition", "docs/evaluation.md"}};
  const std::string text = report.dump(2) + "\n";
  rbd::host::write_file_atomic(r.out_dir + "/report.json", text);
  if (!o.json_path.empty()) rbd::host::write_file_atomic(o.json_path, text);

  std::printf("rbd-eval: %s model, %s split, %lld trajectories, horizon %lld (frames %lld..%lld from frames 0..%lld)\n",
              config.json.at("model").get<std::string>().c_str(), o.split.c_str(),
              static_cast<long long>(r.trajectories), static_cast<long long>(H), static_cast<long long>(N),
              static_cast<long long>(N + H - 1), static_cast<long long>(N - 1));
  std::printf("  pixel MSE x1e3 (prediction):     %.3f +- %.3f\n", r.pixel_mse_x1e3_mean, r.pixel_mse_x1e3_std);
  std::printf("  pixel MSE x1e3 (hold frame %lld):  %.3f\n", static_cast<long long>(N - 1), r.hold_pixel_mse_x1e3_mean);
  if (!r.refused.empty()) {
    std::printf("  left out, as the flight runtime refuses their rate (or not finite): %zu of %zu trajectories:",
                r.refused.size(), trajectories.size());
    for (std::int64_t k : r.refused) std::printf(" %lld", static_cast<long long>(k));
    std::printf("\n");
  }
  if (r.has_latent) {
    std::printf("  pixel MSE x1e3 (autoencoder):    %.3f\n", r.ae_pixel_mse_x1e3);
    std::printf("  latent attitude error (encoder): mean %.2f deg, median %.2f deg, max %.2f deg; prediction at t=%lld: %.2f deg\n",
                r.latent_encoder_error_deg_mean, r.latent_encoder_error_deg_median, r.latent_encoder_error_deg_max,
                static_cast<long long>(N + H - 1), r.latent_prediction_error_deg_mean.back());
    std::printf("  encoder median up to the half turns about J's principal axes: %.2f deg\n",
                r.latent_encoder_error_deg_median_up_to_symmetry);
  } else {
    std::printf("  autoencoder error, latent attitude error, principal moments: not defined for hgn\n"
                "    (its latent is not a rotation, it has no J, and its encoder takes two frames; null in report.json)\n");
  }
  if (r.has_inertia) {
    std::printf("  principal moments (normalised):  learned %.4f %.4f %.4f | true %.4f %.4f %.4f | max rel. error %.3f\n",
                r.learned_moments[0], r.learned_moments[1], r.learned_moments[2], r.true_moments[0], r.true_moments[1],
                r.true_moments[2], r.moments_max_rel_error);
  }
  std::printf("  written: %s/{report.json, per_step.csv, per_step_mse.png, strip.png}\n", r.out_dir.c_str());
  return r;
}

}  // namespace rbd::trainer
