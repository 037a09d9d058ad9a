// rbd-baseline: an lstm or node latent-dynamics baseline on a trained so3
// run's encoder and decoder (baseline.h, docs/training.md).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>

#include "baseline.h"
#include "memory.h"

int main(int argc, char** argv) {
  rbd::host::retain_freed_memory(argv);
  rbd::trainer::BaselineOptions o;
  CLI::App app{
      "Train a latent-dynamics baseline (lstm or node) on a trained so3 run's encoder and decoder, both held\n"
      "fixed: it sees --observe frames of each window and predicts the next --horizon, the protocol of\n"
      "`rbd-eval --observe N` and of the so3 model's state fit. Self-supervised: the loss compares its\n"
      "predicted latent attitudes with the encoder's own (and, with --w-dyn, the decoded images with the\n"
      "frames); checkpoint_best.pt has the lowest validation loss. Writes an rbd-run directory for rbd-eval\n"
      "(config.json, split.json, checkpoint_{last,best}.pt, learning_curve.jsonl). docs/training.md."};
  app.add_option("--from", o.source_run, "so3 run directory whose encoder and decoder the baseline takes")->required();
  app.add_option("--checkpoint", o.source_checkpoint, "the source's checkpoint: best | last")
      ->check(CLI::IsMember({"best", "last"}))->capture_default_str();
  app.add_option("--model", o.model, "lstm | node")->check(CLI::IsMember({"lstm", "node"}))->capture_default_str();
  app.add_option("--out", o.out_dir, "run directory to write")->required();
  app.add_option("--observe", o.observe, "frames seen per window (>= 3)")->check(CLI::Range(3, 256))->capture_default_str();
  app.add_option("--horizon", o.horizon, "frames predicted after them")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--minutes", o.minutes, "training time (the steps alone; a resumed run adds up)")->capture_default_str();
  app.add_option("--max-steps", o.max_steps, "also stop after this many steps in all (0: no limit)")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--batch", o.batch, "windows per step")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--lr", o.lr, "Adam learning rate")->capture_default_str();
  app.add_option("--grad-clip", o.grad_clip, "gradient norm clip")->capture_default_str();
  app.add_option("--w-latent", o.w_latent, "weight of the latent term: mean ||R_pred - R_enc||_F^2")->capture_default_str();
  app.add_option("--w-dyn", o.w_dyn, "weight of the pixel term: mean MSE of the decoded predictions")->capture_default_str();
  app.add_option("--threads", o.threads, "CPU threads for LibTorch (0: its default)")->capture_default_str();
  app.add_option("--device", o.device, "cpu | cuda")->check(CLI::IsMember({"cpu", "cuda"}))->capture_default_str();
  app.add_option("--seed", o.seed, "initial weights and windows")->capture_default_str();
  app.add_flag("--resume", o.resume, "continue the run in --out (same options; --minutes may grow)");
  app.add_option("--curve-minutes", o.curve_minutes,
                 "a learning-curve point, the validation loss and the checkpoints this often (training minutes)")
      ->capture_default_str();
  app.add_option("--curve-trajectories", o.curve_trajectories, "validation trajectories of the learning curve")
      ->check(CLI::PositiveNumber)->capture_default_str();
  bool quiet = false;
  app.add_flag("--quiet", quiet, "no progress bar");
  CLI11_PARSE(app, argc, argv);
  o.progress = !quiet;
  try {
    rbd::trainer::run_baseline_training(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-baseline: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
