// rbd-score: score a model in the flight runtime on the trajectories of a
// dataset, the way `./rbd demo` does: from frames 0 and 1 of each
// trajectory, predict frames 2 .. horizon + 1 and compare them with the
// rendered truth (pixel MSE), and the predicted attitudes with the true
// ones after aligning the latent frames (docs/evaluation.md).
#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <random>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "alignment.h"
#include "atomic_output.h"
#include "frame_io.h"
#include "model_file.h"
#include "npy.h"
#include "rbd/attitude_tracker.h"
#include "rbd/predictor.h"
#include "rbd/state_fit.h"
#include "rbd/so3.h"

namespace {

using rbd::tools::Image;

constexpr double kRadToDeg = 57.29577951308232;

Eigen::Matrix3d to_eigen(const rbd::Mat3& R) {
  Eigen::Matrix3d out;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out(r, c) = static_cast<double>(R.m[r][c]);
  return out;
}

struct MeanStd {
  double mean = 0.0, std = 0.0;
};

MeanStd mean_std(const std::vector<double>& v) {  // population std, as rbd-eval
  MeanStd r;
  if (v.empty()) return r;
  for (double x : v) r.mean += x;
  r.mean /= static_cast<double>(v.size());
  for (double x : v) r.std += (x - r.mean) * (x - r.mean);
  r.std = std::sqrt(r.std / static_cast<double>(v.size()));
  return r;
}

void fail_on(rbd::Status st, const char* what) {
  if (!rbd::ok(st)) {
    throw std::runtime_error(std::string(what) + " returned " + rbd::status_name(st));
  }
}

// One trajectory's scores, or the call that refused it (a status is the
// runtime's answer, so the trajectory is reported, not the run stopped).
struct TrajectoryScore {
  rbd::Status status = rbd::Status::kOk;
  const char* failed_call = "";
  std::vector<Eigen::Matrix3d> encoded, encoded_truth, predicted, predicted_truth;
  std::vector<double> mse_per_step;
  double mse = 0.0, hold = 0.0;
  std::vector<Image> strip_truth, strip_pred;
  std::uint32_t filter_rejected = 0;
  // The estimated body rate (latent body frame) and the true one (the
  // dataset's body frame) at the frame the state is estimated for.
  Eigen::Vector3d omega_estimated = Eigen::Vector3d::Zero(), omega_true = Eigen::Vector3d::Zero();
  bool refused(rbd::Status st, const char* call) {
    if (rbd::ok(st)) return false;
    status = st;
    failed_call = call;
    return true;
  }
};

// How the state at the last seen frame is estimated from N >= 3 frames.
struct FilterSettings {
  bool enabled = false;            // the attitude filter instead of the batch fit
  float sigma_rad = 0.0f;          // the encoder's attitude error per axis, 1 sigma (0: the model file's)
  std::uint32_t drop_every = 0;    // frames t >= 2 with t % drop_every == 0 are missing (0: none)
  std::uint32_t acquire_frames = 5;  // the batch fit's frames that start the filter (3 .. rbd::kTrackerHistory)
};

// The state at frame seen.size() - 1 from the attitude tracker
// (rbd/attitude_tracker.h: the filter, acquired by the batch fit of the
// first fs.acquire_frames frames and again after three measurements in a
// row are gated out), fed frame by frame; frames t >= 2 with
// t % fs.drop_every == 0 are missing. *rejected counts the measurements the
// gate refused.
rbd::Status filtered_state(const rbd::Model& m, const std::vector<rbd::Mat3>& seen, const FilterSettings& fs,
                           rbd::RigidBodyState* out, std::uint32_t* rejected) {
  rbd::TrackerConfig config = rbd::tracker_config_with_sigma(fs.sigma_rad);  // main resolves 0 to the file's noise
  config.acquire_frames = fs.acquire_frames;
  rbd::AttitudeTracker tracker{};
  rbd::Status st = rbd::tracker_init(config, &tracker);
  for (std::size_t t = 0; rbd::ok(st) && t < seen.size(); ++t) {
    if (fs.drop_every != 0 && t >= 2 && t % fs.drop_every == 0) {
      st = rbd::tracker_miss(m.inertia, m.integrator, config, &tracker);
    } else {
      st = rbd::tracker_measure(seen[t], m.inertia, m.integrator, config, &tracker, nullptr);
    }
  }
  if (rbd::ok(st) && !tracker.acquired) st = rbd::Status::kNotInitialised;  // never acquired: no state
  *out = tracker.filter.estimate;
  *rejected = tracker.gated;
  return st;
}

struct ScoringContext {
  const rbd::Model* model;
  FilterSettings filter;
  rbd::Predictor* predictor;
  std::function<const std::uint8_t*(std::int64_t, std::int64_t)> frame;
  std::function<Eigen::Matrix3d(std::int64_t, std::int64_t)> true_R;
  std::function<Eigen::Vector3d(std::int64_t, std::int64_t)> true_omega;
  std::size_t image_bytes;
  std::uint32_t observe, horizon;
  double image_noise;  // pixel levels, 1 sigma, added to the seen frames (0: none)
};

// Frame t of trajectory k as the camera gives it: with image noise, each
// pixel plus a normal draw of that sigma (seeded by k and t), rounded and
// clamped to [0, 255].
Image seen_frame(const ScoringContext& c, std::int64_t k, std::int64_t t) {
  const std::uint8_t* f = c.frame(k, t);
  Image out(f, f + c.image_bytes);
  if (c.image_noise <= 0.0) return out;
  std::mt19937_64 rng(0x9E3779B97F4A7C15ull ^ (static_cast<std::uint64_t>(k) << 20) ^ static_cast<std::uint64_t>(t));
  std::normal_distribution<double> noise(0.0, c.image_noise);
  for (std::uint8_t& p : out) p = static_cast<std::uint8_t>(std::clamp(std::lround(p + noise(rng)), 0L, 255L));
  return out;
}

// Frames 0 .. observe-1 -> state -> frames observe .. observe+horizon-1.
TrajectoryScore score_trajectory(const ScoringContext& c, std::int64_t k, bool keep_strip) {
  TrajectoryScore r;
  std::vector<rbd::Mat3> seen(c.observe);
  std::vector<Image> camera;
  for (std::uint32_t t = 0; t < c.observe; ++t) camera.push_back(seen_frame(c, k, t));
  for (std::uint32_t t = 0; t < c.observe; ++t) {
    if (r.refused(c.predictor->encode(camera[t].data(), c.image_bytes, &seen[t]), "encode")) return r;
    r.encoded.push_back(to_eigen(seen[t]));
    r.encoded_truth.push_back(c.true_R(k, t));
  }
  // The state at frame 0 (two frames) or at frame N-1 (fitted); `skip`
  // rollout states lie before frame N, the first one scored.
  rbd::EstimatedState s{};
  std::uint32_t skip = 0;
  if (c.observe == 2) {
    if (r.refused(c.predictor->estimate_state(camera[0].data(), camera[1].data(), c.image_bytes, &s), "estimate_state")) {
      return r;
    }
    skip = 1;
  } else if (c.filter.enabled) {
    rbd::RigidBodyState x{};
    if (r.refused(filtered_state(*c.model, seen, c.filter, &x, &r.filter_rejected), "attitude filter")) return r;
    s.inertial_q_body = x.inertial_q_body;
    s.pi_body = x.pi_body;
  } else if (r.refused(c.predictor->estimate_state_fitted(seen.data(), c.observe, &s), "estimate_state_fitted")) {
    return r;
  }
  const rbd::Vec3 w = rbd::body_angular_velocity_from_momentum(s.pi_body, c.model->inertia.J_inv);
  r.omega_estimated = Eigen::Vector3d(w.x, w.y, w.z);
  r.omega_true = c.true_omega(k, c.observe == 2 ? 0 : c.observe - 1);
  // future[skip + j - 1] is the state at frame observe + j - 1.
  std::vector<rbd::RigidBodyState> future(c.horizon + 1);
  if (r.refused(c.predictor->rollout(s.state(), c.horizon + skip, future.data(), c.horizon + 1), "rollout")) return r;
  Image decoded(c.image_bytes);
  const Image given(c.frame(k, c.observe - 1), c.frame(k, c.observe - 1) + c.image_bytes);
  for (std::uint32_t j = 1; j <= c.horizon; ++j) {
    const rbd::Mat3 R = rbd::quat_to_matrix(future[skip + j - 1].inertial_q_body);
    if (r.refused(c.predictor->decode(R, decoded.data(), decoded.size()), "decode")) return r;
    const std::uint8_t* truth = c.frame(k, c.observe + j - 1);
    const Image truth_image(truth, truth + c.image_bytes);
    const double e = rbd::tools::pixel_mse(truth_image, decoded);
    r.mse += e / c.horizon;
    r.hold += rbd::tools::pixel_mse(truth_image, given) / c.horizon;
    r.mse_per_step.push_back(e);
    r.predicted.push_back(to_eigen(R));
    r.predicted_truth.push_back(c.true_R(k, c.observe + j - 1));
    if (keep_strip) {
      r.strip_truth.push_back(truth_image);
      r.strip_pred.push_back(decoded);
    }
  }
  return r;
}

template <typename T>
void append(std::vector<T>* to, const std::vector<T>& from) {
  to->insert(to->end(), from.begin(), from.end());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Score a model in the flight runtime on a dataset: for each trajectory, frames 0 and 1 -> state ->\n"
      "frames 2 .. horizon+1 predicted autoregressively (RK4 with the model's J, then the decoder).\n"
      "With --observe N >= 3, the state is fitted to frames 0 .. N-1 instead (estimate_state_fitted)\n"
      "and frames N .. N+horizon-1 are predicted.\n"
      "Prints the pixel MSE x1e3 (mean over the predicted frames, then mean +- std over trajectories)\n"
      "and the attitude error of the predicted attitudes after aligning the latent frame to the true\n"
      "one (fixed rotations fitted to the encoded frames 0 .. N-1 of all scored trajectories). For scale,\n"
      "it also scores the naive prediction that holds the last seen frame still."};
  std::string model_path, dataset, json_path, strip_path, row_label, split_file, split_name = "test";
  std::int64_t trajectories = 0, strip_traj = 0;
  std::uint32_t horizon = 30, observe = 2;
  app.add_option("--model", model_path, "model file (.rbdm)")->required();
  app.add_option("--dataset", dataset, "dataset directory (images.npy, quat.npy)")->required();
  app.add_option("--split-file", split_file, "score the trajectories of a split: a run's split.json (rbd-train)");
  app.add_option("--split", split_name, "with --split-file: train | val | test")
      ->check(CLI::IsMember({"train", "val", "test"}))
      ->capture_default_str();
  app.add_option("--trajectories", trajectories, "score the first N trajectories (of the split) (0: all)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--horizon", horizon, "predicted frames scored per trajectory")
      ->check(CLI::Range(1u, 10000u))
      ->capture_default_str();
  app.add_option("--observe", observe,
                 "frames seen per trajectory: 2, the paper's two-frame estimate, or N >= 3, the state fitted to N frames")
      ->check(CLI::Range(2u, rbd::kMaxFitFrames))
      ->capture_default_str();
  std::string estimator = "fit";
  double filter_sigma_deg = 0.0, image_noise = 0.0;
  FilterSettings filter;
  app.add_option("--estimator", estimator,
                 "with --observe N >= 3: fit (the batch state fit, estimate_state_fitted) or filter (the attitude "
                 "filter over the N frames, rbd/attitude_filter.h)")
      ->check(CLI::IsMember({"fit", "filter"}))
      ->capture_default_str();
  app.add_option("--filter-sigma-deg", filter_sigma_deg,
                 "with --estimator filter: the encoder's attitude error per axis (0: the model file's calibrated "
                 "attitude noise, 4 where the file has none)")
      ->check(CLI::Range(0.0, 90.0))
      ->capture_default_str();
  app.add_option("--image-noise", image_noise,
                 "add normal noise of this sigma (pixel levels, 0..255 scale) to every seen frame before it is encoded "
                 "(seeded by trajectory and frame; the scores compare with the clean frames)")
      ->check(CLI::Range(0.0, 128.0))
      ->capture_default_str();
  app.add_option("--drop-every", filter.drop_every,
                 "with --estimator filter: frames t >= 2 with t % K == 0 are missing (5: 20 % of the frames; 0: none)")
      ->check(CLI::Range(0u, 1000u))
      ->capture_default_str();
  app.add_option("--acquire-frames", filter.acquire_frames,
                 "with --estimator filter: the first K frames start it through the batch state fit (3 <= K <= N)")
      ->check(CLI::Range(3u, rbd::kTrackerHistory))
      ->capture_default_str();
  app.add_option("--strip", strip_path, "write a PNG strip (truth over prediction) of one trajectory");
  app.add_option("--strip-traj", strip_traj, "which scored trajectory --strip shows (0: the first)")
      ->capture_default_str();
  app.add_option("--json", json_path, "also write the scores to this file");
  app.add_option("--row", row_label, "print one table row, labelled LABEL, instead of the report");
  CLI11_PARSE(app, argc, argv);
  filter.enabled = estimator == "filter";
  filter.sigma_rad = static_cast<float>(filter_sigma_deg / kRadToDeg);
  try {
    if (filter.enabled && observe < 3) throw std::runtime_error("--estimator filter needs --observe N >= 3");
    if (!filter.enabled && filter.drop_every != 0) throw std::runtime_error("--drop-every needs --estimator filter");
    if (filter.enabled && filter.acquire_frames > observe) {
      throw std::runtime_error("--acquire-frames " + std::to_string(filter.acquire_frames) + " above --observe " +
                               std::to_string(observe));
    }
    const rbd::tools::ModelFile f(model_path);
    if (f.status != rbd::Status::kOk) {
      std::fprintf(stderr, "rbd-score: %s: invalid model: %s\n", model_path.c_str(), f.describe_failure().c_str());
      return 1;
    }
    const rbd::Model& m = f.model;
    if (!m.has_decoder) {
      throw std::runtime_error(model_path + ": the model has no decoder, so its predictions cannot be scored as images");
    }
    const std::size_t image_bytes = static_cast<std::size_t>(m.image_height) * m.image_width * m.image_channels;
    const rbd::host::NpyFile images(dataset + "/images.npy");
    images.require_shape({-1, -1, m.image_height, m.image_width, m.image_channels});
    const std::int64_t n = images.shape()[0];
    const std::int64_t frames = images.shape()[1];
    const rbd::host::NpyFile quats(dataset + "/quat.npy");
    quats.require_shape({n, frames, 4});
    if (frames < static_cast<std::int64_t>(horizon) + observe) {
      throw std::runtime_error(dataset + ": trajectories have " + std::to_string(frames) + " frames; --horizon " +
                               std::to_string(horizon) + " after --observe " + std::to_string(observe) + " needs " +
                               std::to_string(horizon + observe));
    }
    std::vector<std::int64_t> scored;  // trajectory indices, in order
    if (split_file.empty()) {
      for (std::int64_t k = 0; k < n; ++k) scored.push_back(k);
    } else {
      std::ifstream in(split_file);
      if (!in) throw std::runtime_error(split_file + ": cannot open");
      const nlohmann::json split = nlohmann::json::parse(in);
      if (!split.contains(split_name)) throw std::runtime_error(split_file + ": no split '" + split_name + "'");
      for (const auto& v : split.at(split_name)) {
        const std::int64_t k = v.get<std::int64_t>();
        if (k < 0 || k >= n) {
          throw std::runtime_error(split_file + ": trajectory " + std::to_string(k) + " outside " + dataset +
                                   " (" + std::to_string(n) + " trajectories): is it the run's dataset?");
        }
        scored.push_back(k);
      }
    }
    if (trajectories > static_cast<std::int64_t>(scored.size())) {
      throw std::runtime_error("--trajectories " + std::to_string(trajectories) + ": only " +
                               std::to_string(scored.size()) + " to score");
    }
    if (trajectories > 0) scored.resize(static_cast<std::size_t>(trajectories));
    if (scored.empty()) throw std::runtime_error("no trajectories to score");
    const std::int64_t count = static_cast<std::int64_t>(scored.size());
    if (!strip_path.empty() && (strip_traj < 0 || strip_traj >= count)) {
      throw std::runtime_error("--strip-traj " + std::to_string(strip_traj) + " outside the scored trajectories [0, " +
                               std::to_string(count) + ")");
    }

    std::vector<std::uint32_t> arena(rbd::required_arena_bytes(m) / 4 + 1);
    rbd::Predictor predictor;
    fail_on(predictor.init(m, arena.data(), arena.size() * 4), "init");

    auto frame = [&](std::int64_t k, std::int64_t t) {
      return images.as_uint8() + (k * frames + t) * static_cast<std::int64_t>(image_bytes);
    };
    auto true_R = [&](std::int64_t k, std::int64_t t) {
      return rbd::host::quat_to_matrix_d(quats.as_float64() + (k * frames + t) * 4);
    };

    std::vector<double> mse_per_traj, hold_per_traj;
    std::vector<std::int64_t> scored_ids;
    std::vector<double> mse_per_step(horizon, 0.0);
    std::vector<Eigen::Matrix3d> encoded, encoded_truth, predicted, predicted_truth;
    nlohmann::json failed = nlohmann::json::array();
    const rbd::host::NpyFile omegas(dataset + "/omega.npy");
    omegas.require_shape({n, frames, 3});
    auto true_omega = [&](std::int64_t k, std::int64_t t) {
      const double* w = omegas.as_float64() + (k * frames + t) * 3;
      return Eigen::Vector3d(w[0], w[1], w[2]);
    };
    if (filter.enabled && filter.sigma_rad <= 0.0f) {
      filter.sigma_rad = predictor.tracker_config().noise.measurement_sigma;  // the file's, or the default
      filter_sigma_deg = static_cast<double>(filter.sigma_rad) * kRadToDeg;
    }
    const ScoringContext ctx{&m,         filter,  &predictor, frame,      true_R,
                             true_omega, image_bytes, observe, horizon, image_noise};
    std::vector<Eigen::Vector3d> omega_estimated, omega_true;
    std::uint64_t filter_rejected = 0;
    for (std::int64_t i = 0; i < count; ++i) {
      const std::int64_t k = scored[static_cast<std::size_t>(i)];
      const TrajectoryScore r = score_trajectory(ctx, k, !strip_path.empty() && i == strip_traj);
      if (!rbd::ok(r.status)) {
        std::fprintf(stderr, "rbd-score: trajectory %lld: %s returned %s; not scored\n", static_cast<long long>(k),
                     r.failed_call, rbd::status_name(r.status));
        failed.push_back({{"trajectory", k}, {"call", r.failed_call}, {"status", rbd::status_name(r.status)}});
        continue;
      }
      filter_rejected += r.filter_rejected;
      omega_estimated.push_back(r.omega_estimated);
      omega_true.push_back(r.omega_true);
      append(&encoded, r.encoded);
      append(&encoded_truth, r.encoded_truth);
      append(&predicted, r.predicted);
      append(&predicted_truth, r.predicted_truth);
      for (std::uint32_t j = 0; j < horizon; ++j) mse_per_step[j] += r.mse_per_step[j];
      mse_per_traj.push_back(1e3 * r.mse);
      hold_per_traj.push_back(1e3 * r.hold);
      scored_ids.push_back(k);
      if (!r.strip_truth.empty()) {
        const std::filesystem::path parent = std::filesystem::path(strip_path).parent_path();
        if (!parent.empty()) std::filesystem::create_directories(parent);
        rbd::tools::write_strip(strip_path, r.strip_truth, r.strip_pred, static_cast<int>(m.image_height),
                                static_cast<int>(m.image_width));
      }
    }
    const std::int64_t n_scored = static_cast<std::int64_t>(mse_per_traj.size());
    if (n_scored == 0) throw std::runtime_error("every trajectory was refused by the runtime (see above)");
    const rbd::host::AttitudeAlignment alignment = rbd::host::align_attitudes(encoded, encoded_truth);
    const std::vector<double> pred_err = rbd::host::aligned_angle_errors(alignment, predicted, predicted_truth);
    std::vector<double> last_err;
    for (std::size_t i = horizon - 1; i < pred_err.size(); i += horizon) last_err.push_back(pred_err[i] * kRadToDeg);
    std::vector<double> pred_err_deg;
    for (double e : pred_err) pred_err_deg.push_back(e * kRadToDeg);
    // The rate error in the latent body frame: latent ~ A truth C^T makes the
    // latent body rate C omega_true.
    std::vector<double> rate_rel, rate_deg_per_frame;
    for (std::size_t i = 0; i < omega_true.size(); ++i) {
      const Eigen::Vector3d d = omega_estimated[i] - alignment.C * omega_true[i];
      rate_rel.push_back(d.norm() / std::max(omega_true[i].norm(), 1e-12));
      rate_deg_per_frame.push_back(d.norm() * m.integrator.dt * kRadToDeg);
    }
    std::vector<double> rate_sorted = rate_rel;
    std::sort(rate_sorted.begin(), rate_sorted.end());
    const MeanStd rate = mean_std(rate_rel);
    const MeanStd rate_deg = mean_std(rate_deg_per_frame);
    const MeanStd mse = mean_std(mse_per_traj);
    const MeanStd att = mean_std(pred_err_deg);
    const MeanStd hold = mean_std(hold_per_traj);
    const MeanStd att_last = mean_std(last_err);
    // Per trajectory: the mean predicted error, and the encoder's aligned error on each observed frame.
    const std::vector<double> enc_err = rbd::host::aligned_angle_errors(alignment, encoded, encoded_truth);
    nlohmann::json per_traj = nlohmann::json::array();
    std::vector<double> traj_means;
    for (std::int64_t t = 0; t < n_scored; ++t) {
      double sum = 0.0;
      for (std::uint32_t s = 0; s < horizon; ++s) sum += pred_err_deg[static_cast<std::size_t>(t) * horizon + s];
      traj_means.push_back(sum / horizon);
      std::vector<double> frames_deg;
      for (std::uint32_t s = 0; s < observe; ++s) {
        frames_deg.push_back(enc_err[static_cast<std::size_t>(t) * observe + s] * kRadToDeg);
      }
      per_traj.push_back({{"trajectory", scored_ids[static_cast<std::size_t>(t)]},
                          {"predicted_mean", traj_means.back()}, {"encoder", frames_deg}});
    }
    std::vector<double> sorted_means = traj_means;
    std::sort(sorted_means.begin(), sorted_means.end());
    const double traj_median = sorted_means[sorted_means.size() / 2];

    nlohmann::json j;
    j["model"] = model_path;
    j["dataset"] = dataset;
    j["trajectories"] = n_scored;
    j["trajectories_refused"] = failed;
    if (!split_file.empty()) j["split"] = {{"file", split_file}, {"name", split_name}};
    j["horizon"] = horizon;
    j["pixel_mse_x1e3"] = {{"mean", mse.mean}, {"std", mse.std}};
    j["observed_frames"] = observe;
    j["estimator"] = observe == 2 ? "two frames" : estimator;
    j["image_noise"] = image_noise;
    if (filter.enabled) {
      j["filter"] = {{"sigma_deg", filter_sigma_deg}, {"drop_every", filter.drop_every},
                     {"acquire_frames", filter.acquire_frames},
                     {"gate", rbd::kFilterGateChi2_3dof_999}, {"measurements_rejected", filter_rejected}};
    }
    j["hold_last_seen_pixel_mse_x1e3"] = {{"mean", hold.mean}, {"std", hold.std}};
    if (observe == 2) j["hold_frame_1_pixel_mse_x1e3"] = {{"mean", hold.mean}, {"std", hold.std}};
    std::vector<double> per_step;
    for (double e : mse_per_step) per_step.push_back(1e3 * e / static_cast<double>(n_scored));
    j["pixel_mse_x1e3_per_step"] = per_step;
    j["rate_error"] = {{"relative_mean", rate.mean},
                       {"relative_median", rate_sorted[rate_sorted.size() / 2]},
                       {"deg_per_frame_mean", rate_deg.mean},
                       {"at_frame", observe == 2 ? 0 : observe - 1},
                       {"definition", "|omega_estimated - C omega_true| / |omega_true|, C the alignment's body rotation"}};
    j["attitude_error_deg"] = {{"encoder_mean", alignment.mean_rad * kRadToDeg},
                               {"encoder_median", alignment.median_rad * kRadToDeg},
                               {"predicted_mean", att.mean},
                               {"predicted_std", att.std},
                               {"predicted_last_step_mean", att_last.mean},
                               {"predicted_trajectory_median", traj_median},
                               {"per_trajectory", per_traj},
                               {"alignment", "latent ~ A truth C^T, least squares over the encoded frames 0 .. " +
                                                 std::to_string(observe - 1)}};
    if (!json_path.empty()) rbd::host::write_file_atomic(json_path, j.dump(2) + "\n");
    if (!row_label.empty()) {
      std::printf("%-24s %8.2f +- %-6.2f %8.2f %10.1f %10.1f %10.1f\n", row_label.c_str(), mse.mean, mse.std,
                  hold.mean, alignment.mean_rad * kRadToDeg, att.mean, att_last.mean);
    } else {
      std::printf("%s on %s: %lld trajectories, frames %u..%u predicted from %s\n", model_path.c_str(), dataset.c_str(),
                  static_cast<long long>(n_scored), observe, observe + horizon - 1,
                  observe == 2 ? "frames 0 and 1"
                  : filter.enabled ? ("the attitude filter over frames 0.." + std::to_string(observe - 1)).c_str()
                                   : ("the state fitted to frames 0.." + std::to_string(observe - 1)).c_str());
      if (image_noise > 0.0) std::printf("  image noise             sigma %.1f pixel levels on the seen frames\n", image_noise);
      if (filter.enabled) {
        std::printf("  filter                  sigma %.2f deg, every %u-th frame missing, %llu measurements gated out\n",
                    filter_sigma_deg, filter.drop_every, static_cast<unsigned long long>(filter_rejected));
      }
      std::printf("  pixel MSE x1e3          %.3f +- %.3f (frame %u held still: %.3f)\n", mse.mean, mse.std, observe - 1,
                  hold.mean);
      std::printf("  attitude error (deg)    encoder mean %.2f median %.2f, predicted mean %.2f, at frame %u %.2f\n",
                  alignment.mean_rad * kRadToDeg, alignment.median_rad * kRadToDeg, att.mean, observe + horizon - 1,
                  att_last.mean);
      std::printf("  body rate error         %.1f %% of the rate (median %.1f %%), %.2f deg per frame, at frame %u\n",
                  100.0 * rate.mean, 100.0 * rate_sorted[rate_sorted.size() / 2], rate_deg.mean,
                  observe == 2 ? 0u : observe - 1);
      if (!failed.empty()) {
        std::printf("  refused by the runtime  %zu of %lld trajectories (not in the scores above):", failed.size(),
                    static_cast<long long>(count));
        for (const auto& f : failed) {
          std::printf(" %lld (%s)", static_cast<long long>(f["trajectory"].get<std::int64_t>()),
                      f["status"].get<std::string>().c_str());
        }
        std::printf("\n");
      }
      if (!strip_path.empty()) std::printf("  strip                   %s\n", strip_path.c_str());
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-score: %s\n", e.what());
    return 1;
  }
}
