// Training: options, the run directory, checkpoints, resume. Torch-free
// interface (the implementation is in train.cpp), so that the command-line
// front end and the tests compile quickly.
//
// Run directory (docs/training.md):
//   config.json        the options that define the run (checked on --resume)
//   split.json         trajectory indices of train / val / test and the seed
//   checkpoint_last.pt model, optimiser, epoch/batch position, RNG state
//   checkpoint_best.pt the same at the epoch with the lowest validation L_dyn
//   metrics.jsonl      one JSON object per finished epoch
//   learning_curve.jsonl  one JSON object per learning-curve point (every
//                      --curve-minutes of training; learning_curve.h)
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace rbd::trainer {

struct TrainOptions {
  std::string data_dir;
  std::string model = "so3";        // so3 | lstm | node | hgn
  std::string out_dir;
  std::int64_t epochs = 100;
  double max_minutes = 0.0;         // 0: no limit
  std::int64_t batch = 256;
  std::int64_t seq_len = 10;        // frames per training window (>= 3)
  double lr = 1e-3;
  double weight_decay = 1e-5;
  double grad_clip = 1.0;
  int threads = 0;                  // 0: LibTorch's default
  std::string device = "cpu";       // cpu | cuda
  std::uint64_t seed = 0;
  bool resume = false;
  std::string loss_preset;          // all | dyn | dyn-ae | dyn-latent; empty: all (so3), dyn-ae (lstm, node);
                                    // hgn has its own loss and takes none
  // Explicit weights override the preset; negative means "from the preset".
  double w_ae = -1.0, w_dyn = -1.0, w_latent_r = -1.0, w_latent_pi = -1.0, w_spread = -1.0,
         w_rotate = -1.0, w_consensus = -1.0, w_conservation = -1.0, w_fit = -1.0;
  // A curriculum (schedule.h) replaces the weights above by its stages'.
  std::string schedule;
  double lr_inertia = 0.0;          // Adam learning rate of J (so3); 0: --lr
  // A diagnostic ceiling that trains against the truth (learning_curve.h):
  // "" (a normal run), supervised-encoder or supervised-decoder.
  std::string diagnostic;
  // rbd-chart's chart.npy: per-frame attitudes computed from the images alone,
  // for the chart term (schedule key chart=W); empty: none.
  std::string chart;
  // A run directory whose checkpoint_last.pt gives the initial weights (the
  // networks, J and BatchNorm statistics; not the optimiser's moments, the
  // window count or the generator). For screening losses from a given
  // encoder; a run started from a diagnostic run is itself marked
  // diagnostic (its weights saw the truth).
  std::string init_from;
  // A model file (.rbdm) whose J (verified by the flight runtime) is the
  // initial J, still learned (so3; applied after init_from, not on resume).
  // For a run on rbd-relabel's chart, which lies in that model's latent
  // frame: J need not travel there from a random start (experiments.md E77).
  std::string init_inertia_from;
  // Learning curve (learning_curve.h): a point every curve_minutes of
  // training time (0: none) on curve_trajectories validation trajectories,
  // predictions curve_horizon frames ahead.
  double curve_minutes = 2.0;
  std::int64_t curve_trajectories = 32;
  std::int64_t curve_horizon = 30;
  std::int64_t substeps = 1;        // integration steps per dt (so3, node: RK4; hgn: leapfrog)
  std::int64_t encoder_width = 1;   // EncoderImpl's width (models.h): 1 is the paper's encoder
  // checkpoint_last.pt is also written inside an epoch once this many minutes
  // have passed since the last write (0: after every batch), so that a killed
  // process loses at most this much work.
  double checkpoint_minutes = 10.0;
  // Stop with an error after this many consecutive batches whose loss or
  // gradient is not finite (they are skipped); the checkpoints on disk stay
  // those of the last good state.
  std::int64_t max_bad_batches = 20;
  bool progress = true;             // progress bar on stderr
  // Each batch is processed in this many parts whose gradients add up
  // (gradient accumulation; BatchNorm statistics are per part).
  std::int64_t micro_batches = 1;
  // Data-parallel training (docs/scale-out.md): world_size processes, each
  // with `batch` windows per step, gradients averaged by an all-reduce over
  // a c10d Gloo process group that meets at master_addr:master_port. Rank 0
  // writes the run directory; a rank that stops makes the others fail within
  // dist_timeout_seconds.
  int world_size = 1;
  int rank = 0;
  std::string master_addr = "127.0.0.1";
  int master_port = 29500;
  double dist_timeout_seconds = 120.0;
  // If set, one line per step: epoch, batch and a hash of the whole model
  // (parameters and buffers), for checking that ranks stay identical.
  std::string step_log;
};

// Where and how a process joins a data-parallel group (distributed.h).
struct GroupOptions {
  int world_size = 1;
  int rank = 0;
  std::string master_addr = "127.0.0.1";
  int master_port = 29500;
  double timeout_seconds = 120.0;  // rendezvous and every collective
};

// Reads WORLD_SIZE, RANK, MASTER_ADDR and MASTER_PORT from the environment
// into `options` where they are set (command-line flags override them).
// Throws std::runtime_error on a value that is not a number.
void group_options_from_environment(GroupOptions* options);

struct EpochLosses {
  double total = 0, ae = 0, dyn = 0, latent_r = 0, latent_pi = 0;
  double recon = 0, kl = 0;  // hgn
  double spread = 0, rotate = 0, consensus = 0, conservation = 0, fit = 0, chart = 0;
};

struct TrainSummary {
  std::int64_t epochs_done = 0;       // completed epochs in the run directory
  bool stopped_by_time = false;
  std::vector<EpochLosses> train;     // per epoch trained in this call
  std::vector<EpochLosses> val;
  double windows_per_second = 0.0;    // mean over this call
  double best_val_dyn = 0.0;
};

// Trains (or resumes) a run. Throws std::runtime_error with a clear message
// on bad options, data or run directories, and when training diverges
// (max_bad_batches consecutive non-finite batches).
TrainSummary run_training(const TrainOptions& options);

// All parameters and buffers of a checkpoint, by name (tests, tools).
std::map<std::string, std::vector<float>> read_checkpoint_tensors(const std::string& checkpoint_path);

}  // namespace rbd::trainer
