// Learning curves: what a run has learned, measured on a fixed subset of the
// validation trajectories while it trains (docs/training.md "Learning
// curves"), and the diagnostic ceilings that train against the truth.
//
// This header and learning_curve.cpp are the only places of the trainer
// that read the dataset's stored states (quat.npy). They feed the curves and
// the diagnostic runs (--diagnostic), never a loss of a normal run, never the
// choice of a checkpoint, never anything exported; a test trains on a dataset
// whose stored states are scrambled and requires the same model bit for bit.
#pragma once

#include <nlohmann/json.hpp>
#include <torch/types.h>

#include <Eigen/Core>

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "dataset.h"
#include "hgn.h"
#include "models.h"

namespace rbd::trainer {

// The stored attitudes inertial_R_body of frames t0 .. t0+count-1 of each
// (trajectory, t0), (B, count, 3, 3) float32 on `device`.
torch::Tensor load_true_attitudes(const Dataset& data, const std::vector<std::pair<std::int64_t, std::int64_t>>& starts,
                                  std::int64_t count, const torch::Device& device);

// (..., 3, 3) tensor -> its 3x3 matrices in double, in order.
std::vector<Eigen::Matrix3d> to_matrices(const torch::Tensor& R);

// One point of a learning curve, every figure as a flat key of the JSON line
// that learning_curve.jsonl gets (docs/training.md lists them):
//   att_enc_{mean,median}_deg        encoded attitude vs truth, one alignment
//                                    latent ~ A truth C^T for the whole subset;
//   att_enc_traj_{mean,median}_deg   the same with A, C fitted per trajectory
//                                    (right within trajectories, folded across
//                                    them, shows as a gap between the two);
//   att_pred_{mean,last}_deg         predicted attitudes t = 2 .. horizon+1 from
//                                    frames 0, 1 under the subset's alignment;
//   J_m0, J_m1, J_max_rel_err        normalised principal moments (the third is
//                                    1) and their largest relative error (so3);
//   ae_mse_x1e3, pred_mse_x1e3       autoencoder and predicted-frame pixel MSE
//                                    over t = 2 .. horizon+1;
//   hold_mse_x1e3                    holding frame 1 (a reference, constant).
//   att_pred_fit_{mean,last}_deg,    the same horizon, frames N .. N+horizon-1,
//   pred_fit_mse_x1e3                predicted from the state fitted to frames
//                                    0 .. N-1 (models.h predict_observed; so3:
//                                    fit_state), N = fit_observed_frames =
//                                    kFitObservedFrames (when the dataset has
//                                    the frames);
//   hold_fit_mse_x1e3                holding frame N-1 over those frames.
//   decoder_ceiling_mse_x1e3         decode(true attitude) vs the frames, for a
//                                    supervised-decoder ceiling only (its latent
//                                    frame is the truth's by construction).
// hgn has no rotation latent: only pred_mse_x1e3 and hold_mse_x1e3.
constexpr std::int64_t kFitObservedFrames = 20;

class CurveProbe {
 public:
  CurveProbe(const Dataset& data, const std::vector<std::int64_t>& trajectories, std::int64_t horizon,
             const torch::Device& device, bool decoder_ceiling = false);
  // Evaluates in eval mode without gradient and leaves the module in eval
  // mode (the caller switches back to train()). Exactly one of the two is set.
  nlohmann::json measure(SequenceModel* model, HgnModel* hgn) const;
  std::int64_t trajectories() const { return n_traj_; }

 private:
  std::int64_t n_traj_ = 0, horizon_ = 0;
  bool decoder_ceiling_ = false;
  std::int64_t fit_frames_ = 0;          // N of the fitted prediction; 0: none
  torch::Tensor frames_;                 // (n, max(horizon+2, N+horizon), 3, 28, 28)
  torch::Tensor truth_;                  // (n, the same, 3, 3) float64, CPU
  std::array<double, 9> J_true_{};
  double hold_mse_x1e3_ = 0.0, hold_fit_mse_x1e3_ = 0.0;
};

// The first min(n, max_count) of `trajectories`, spread evenly over the list.
std::vector<std::int64_t> curve_subset(const std::vector<std::int64_t>& trajectories, std::int64_t max_count);

// Diagnostic ceilings (docs/experiments.md "Reference curves"): losses that
// use the truth, for runs that show what the networks can reach with labels.
//   supervised-encoder  mean ||encode(x_t) - R_t||_F^2 over the window's frames;
//   supervised-decoder  mean pixel MSE of decode(R_t) vs x_t.
// Such runs are marked in config.json; rbd-export and ./rbd reproduce refuse them.
//   true-inertia        J fixed at the dataset's true inertia, the losses those
//                       of a normal run: what the self-supervised terms reach
//                       when J is right (not a loss on the attitude).
enum class Diagnostic { kNone, kSupervisedEncoder, kSupervisedDecoder, kTrueInertia };
// "" | supervised-encoder | supervised-decoder | true-inertia
Diagnostic parse_diagnostic(const std::string& name);
// True for the diagnostics whose loss reads the stored attitudes.
bool diagnostic_reads_attitudes(Diagnostic mode);
LossTerms diagnostic_losses(SequenceModel& model, const torch::Tensor& windows, const torch::Tensor& true_R,
                            Diagnostic mode);

}  // namespace rbd::trainer

namespace rbd::trainer {

// Rewrites a JSON-lines file (atomically) keeping the lines whose integer
// `key` is <= last; unreadable lines (a torn last line) are dropped. A missing
// file is left missing.
void keep_jsonl_lines_up_to(const std::string& path, const char* key, std::int64_t last);

// Appends CurveProbe points to <run>/learning_curve.jsonl every
// `every_minutes` of training time (0: never); on --resume the points past
// the checkpoint's windows_seen are dropped, as metrics.jsonl drops epochs.
class CurveRecorder {
 public:
  CurveRecorder(std::string path, double every_minutes, std::unique_ptr<CurveProbe> probe);
  bool enabled() const { return probe_ != nullptr && every_minutes_ > 0.0; }
  void keep_up_to(std::int64_t windows_seen) const;
  // True when a point is due at this cumulative training time.
  bool due(double train_seconds) const;
  // The time of the last point (on --resume: the checkpoint's).
  void set_last(double train_seconds, std::int64_t windows_seen) {
    last_seconds_ = train_seconds;
    last_windows_ = windows_seen;
  }
  std::int64_t last_windows() const { return last_windows_; }
  // Measures and appends one line: `position` (minutes, windows_seen, ...)
  // merged with the probe's figures. Returns the line.
  nlohmann::json record(SequenceModel* model, HgnModel* hgn, const nlohmann::json& position);

 private:
  std::string path_;
  double every_minutes_ = 0.0;
  std::unique_ptr<CurveProbe> probe_;
  double last_seconds_ = -1.0;
  std::int64_t last_windows_ = -1;
};

}  // namespace rbd::trainer
