// A training curriculum: stages, each with its own loss weights and window
// length, switched by the number of training windows seen (deterministic
// across --resume, unlike minutes). Torch-free.
//
// Text form (--schedule), stages separated by ';', fields by ',':
//   "until=200000,seq=3,ae=1,latent_r=1,spread=1; seq=10,ae=1,dyn=1,latent_r=1,latent_pi=1"
//   until=N     the stage ends once N windows (all ranks) have been trained;
//               every stage but the last needs one, increasing
//   seq=K       frames per window used in the stage, 3 <= K <= --seq-len (the
//               first K frames of each window; default --seq-len)
//   lr=X        Adam learning rate of the networks in this stage (default
//               --lr; J keeps --lr-inertia when that is set)
//   roll=K      frames per rollout, 3 <= K (models.h LossWeights::rollout_frames;
//               default: the whole window)
//   stride=S    every term sees frames 0, S, 2S, ... of the window only, S dt
//               apart (models.h LossWeights::frame_stride; default 1); at
//               least 3 frames must remain
//   fit_scale=C the fit term's robust scale (models.h fit_loss; default 0:
//               least squares)
//   fit_starts=N the fit's starts per window, 1 <= N <= 16 (models.h
//               fit_loss; default 1)
//   fit_norm=1  the fit term per unit of each window's motion (models.h
//               fit_loss per_motion; default 0)
//   lr_decoder=X the decoder's Adam learning rate in the stage (default: the
//               stage's lr); where any stage sets it, the decoder's
//               parameters form an optimiser group of their own
//   ae_hold=1   the ae term trains the decoder only: its gradient does not
//               reach the encoder (models.h LossWeights::ae_decoder_only;
//               default 0)
//   encoder_eval=1 the encoder runs in evaluation mode in the stage: its
//               BatchNorm layers normalise with their running statistics
//               and leave them as they are (default 0). With ae_hold and no
//               term that reaches the encoder, a decoder stage then leaves
//               the encoder exactly as it was (experiments.md E63)
//   ae, dyn, latent_r, latent_pi, spread, rotate, consensus, conservation, fit, chart
//               loss weights (default 0)
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace rbd::trainer {

struct StageWeights {
  double ae = 0.0, dyn = 0.0, latent_r = 0.0, latent_pi = 0.0, spread = 0.0, rotate = 0.0, consensus = 0.0,
         conservation = 0.0, fit = 0.0, chart = 0.0;
};

struct Stage {
  std::int64_t until_windows = -1;  // -1: the last stage, to the end
  std::int64_t seq_len = 0;         // 0: the run's --seq-len
  std::int64_t rollout_frames = 0;  // 0: the whole window
  std::int64_t frame_stride = 1;    // 1: every frame
  double fit_robust_scale = 0.0;    // 0: least squares
  std::int64_t fit_starts = 1;      // the fit's starts per window
  bool fit_per_motion = false;      // the fit term per unit of motion
  bool ae_decoder_only = false;     // ae trains the decoder only
  bool encoder_eval = false;        // the encoder in evaluation mode (BatchNorm statistics held)
  double lr = 0.0;                  // 0: the run's --lr
  double lr_decoder = 0.0;          // 0: the stage's lr (the decoder's own group only where a stage sets it)
  StageWeights weights;
};

// Throws std::runtime_error naming the bad field.
std::vector<Stage> parse_schedule(const std::string& text, std::int64_t max_seq_len);

// Index of the stage in force after `windows_seen` windows.
std::size_t stage_index(const std::vector<Stage>& stages, std::int64_t windows_seen);

}  // namespace rbd::trainer
