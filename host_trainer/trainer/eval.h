// Evaluation of a trained run (docs/evaluation.md): autoregressive
// prediction from the first two (or N) frames of every trajectory of a split, pixel
// MSE per step and per trajectory, figures, the learned J against the true
// one, and the latent attitude error (the last two and the autoencoder error
// only for models with a rotation latent: not hgn). Torch-free interface.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

namespace rbd::trainer {

struct EvalOptions {
  std::string run_dir;
  std::string split = "test";        // train | val | test (split.json) | all (every trajectory of the data)
  std::int64_t horizon = 30;         // predicted frames scored: t = observed .. observed + horizon - 1
  // Frames seen per trajectory: 2, the paper's two-frame estimate, or N >= 3,
  // the state seen over frames 0 .. N-1 (SequenceModel::predict_observed;
  // not hgn).
  std::int64_t observed = 2;
  std::string checkpoint = "best";   // best | last
  std::string json_path;             // optional extra copy of the report
  std::string out_dir;               // default <run>/eval-<split>-h<horizon> (-o<N>-h<horizon> with N >= 3)
  std::string data_dir;              // default: the run's dataset
  int threads = 0;
  std::string device = "cpu";
  std::int64_t batch = 64;
  bool progress = true;
};

struct EvalReport {
  std::string split;
  std::int64_t horizon = 0;
  std::int64_t trajectories = 0;  // scored: the split's, less `refused`
  // Trajectories whose two-frame prediction is left out, as the flight
  // runtime refuses its rate (kRateOutOfRange) or it is not finite.
  std::vector<std::int64_t> refused;
  double pixel_mse_x1e3_mean = 0.0, pixel_mse_x1e3_std = 0.0;
  std::vector<double> per_step_mean_x1e3, per_step_std_x1e3;  // t = observed .. observed + horizon - 1
  std::int64_t observed = 2;
  // Holding the last seen frame (observed - 1) still, same trajectories.
  double hold_pixel_mse_x1e3_mean = 0.0;
  bool has_latent = false;                                    // so3, lstm, node; false: hgn
  double ae_pixel_mse_x1e3 = 0.0;                             // reconstruction, same frames (has_latent)
  bool has_inertia = false;
  std::array<double, 3> learned_moments{}, true_moments{}, moments_rel_error{};
  double moments_max_rel_error = 0.0;
  double latent_encoder_error_deg_mean = 0.0, latent_encoder_error_deg_max = 0.0;
  double latent_encoder_error_deg_median = 0.0;
  // The median with each frame free to take a half turn about a principal
  // axis of the true J (alignment.h, align_attitudes_up_to_symmetry).
  double latent_encoder_error_deg_median_up_to_symmetry = 0.0;
  std::vector<double> latent_prediction_error_deg_mean;       // the scored steps (has_latent; else empty)
  std::string out_dir;
};

EvalReport run_evaluation(const EvalOptions& options);

}  // namespace rbd::trainer
