// rbd-eval: score a trained run on a split by autoregressive prediction from
// two (or N) frames. docs/evaluation.md.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>

#include "eval.h"
#include "memory.h"

int main(int argc, char** argv) {
  rbd::host::retain_freed_memory(argv);  // memory.h: large tensors are reused, not faulted in again
  rbd::trainer::EvalOptions o;
  CLI::App app{
      "Evaluate a run (docs/evaluation.md): every model gets the first two frames of each trajectory\n"
      "of the split (or the first N, --observe) and predicts the next horizon frames autoregressively. Prints and writes the average\n"
      "pixel MSE x1e3 (mean +- std over trajectories), per-step errors (CSV, PNG), an image strip, the\n"
      "learned J's normalised principal moments against the true ones, and the latent attitude error\n"
      "(these two and the autoencoder error are not defined for hgn runs)."};
  app.add_option("--run", o.run_dir, "run directory written by rbd-train")->required();
  app.add_option("--split", o.split,
                 "train | val | test (the run's split.json) | all (every trajectory of --data: a dataset of the same body "
                 "and dt that no training used, e.g. longer trajectories)")
      ->check(CLI::IsMember({"train", "val", "test", "all"}))->capture_default_str();
  app.add_option("--horizon", o.horizon, "predicted frames scored")->capture_default_str();
  app.add_option("--observe", o.observed,
                 "frames seen per trajectory: 2 (the paper's two-frame estimate) or N >= 3, the state seen over\n"
                 "frames 0 .. N-1 (so3: the fitted torque-free trajectory; lstm: its warm-up; node: its fitted\n"
                 "initial state); frames N .. N+horizon-1 are scored (not hgn)")
      ->check(CLI::Range(2, 256))->capture_default_str();
  app.add_option("--checkpoint", o.checkpoint, "best | last")->check(CLI::IsMember({"best", "last"}))->capture_default_str();
  app.add_option("--json", o.json_path, "also write the report to this file");
  app.add_option("--out", o.out_dir, "output directory (default <run>/eval-<split>-h<horizon>; with --observe N >= 3, eval-<split>-o<N>-h<horizon>)");
  app.add_option("--data", o.data_dir, "dataset directory (default: the one the run was trained on)");
  app.add_option("--threads", o.threads, "CPU threads for LibTorch (0: its default)")->capture_default_str();
  app.add_option("--device", o.device, "cpu | cuda")->check(CLI::IsMember({"cpu", "cuda"}))->capture_default_str();
  app.add_option("--batch", o.batch, "trajectories per batch")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    rbd::trainer::run_evaluation(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-eval: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
