// Latent-dynamics baselines on a trained encoder (docs/training.md,
// "Baselines on the learned encoder"): the lstm or the node of models.h
// takes the encoder and the decoder of a trained so3 run, held fixed, and
// learns its dynamics alone, predicting `horizon` frames after `observe`
// frames seen (SequenceModel::predict_observed), the protocol the so3
// model's state fit is scored under.
//
// Why: the baselines trained from scratch with the paper's losses never
// learn an attitude (docs/RESULTS.md), so a comparison with them compares
// encoders. Given the so3 run's encoder, which its label-free chart and
// relabel rounds made, the comparison is between the dynamics models only,
// and every trick the encoder got, the baselines get too.
//
// Self-supervised like every normal run: the loss compares predicted latent
// attitudes with the encoder's own (and, with w_dyn > 0, decoded images with
// the frames); the checkpoint kept as best is the one with the lowest such
// loss on the validation split; the ground truth enters the learning curve
// only (learning_curve.h). Torch-free interface.
//
// Run directory (an rbd-run that rbd-eval reads): config.json (its
// "baseline" object: the options and the source run), split.json (the
// source's), checkpoint_{last,best}.pt, learning_curve.jsonl (the
// CurveProbe's figures with the losses, every curve_minutes of training).
#pragma once

#include <cstdint>
#include <string>

namespace rbd::trainer {

struct BaselineOptions {
  std::string source_run;           // an so3 run (not a diagnostic one)
  std::string source_checkpoint = "last";  // best | last
  std::string model = "lstm";       // lstm | node
  std::string out_dir;
  std::int64_t observe = 20;        // frames seen (>= 3)
  std::int64_t horizon = 30;        // frames predicted after them (>= 1)
  double minutes = 60.0;            // training time (steps only; resumed runs add up)
  std::int64_t max_steps = 0;       // also stop after this many steps in all (0: no limit)
  std::int64_t batch = 64;          // windows per step
  double lr = 1e-3;
  double grad_clip = 1.0;
  // Loss weights: latent  mean ||R_pred - R_enc||_F^2 over the predicted
  // frames; dyn  mean pixel MSE of decode(R_pred) against those frames.
  double w_latent = 1.0, w_dyn = 0.0;
  int threads = 0;                  // 0: LibTorch's default
  std::string device = "cpu";
  std::uint64_t seed = 0;
  bool resume = false;
  double curve_minutes = 2.0;       // a learning-curve point, validation loss and checkpoint this often
  std::int64_t curve_trajectories = 32;
  bool progress = true;
};

struct BaselineSummary {
  std::int64_t steps = 0;
  double train_minutes = 0.0;
  double best_val_loss = 0.0;
};

// Trains (or, with resume, continues) a baseline run. Throws
// std::runtime_error with a clear message on bad options or runs.
BaselineSummary run_baseline_training(const BaselineOptions& options);

}  // namespace rbd::trainer
