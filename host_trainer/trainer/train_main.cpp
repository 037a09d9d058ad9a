// rbd-train: train the paper's model (so3) or a baseline (lstm, node) on a
// dataset. docs/training.md.
#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>

#include "memory.h"
#include "train.h"

int main(int argc, char** argv) {
  rbd::host::retain_freed_memory(argv);  // memory.h: large tensors are reused, not faulted in again
  rbd::trainer::TrainOptions o;
  CLI::App app{
      "Train a model that predicts 3D rigid-body rotation from images (docs/training.md).\n"
      "  so3   the paper's model: image -> SO(3) encoder, learned inertia J, Lie-Poisson RK4, decoder\n"
      "  lstm  LSTM baseline on the same encoder/decoder\n"
      "  node  neural-ODE baseline on the same encoder/decoder\n"
      "Writes <out>/config.json, split.json, checkpoint_{last,best}.pt, metrics.jsonl."};
  app.add_option("--data", o.data_dir, "dataset directory (data/NAME, written by rbd-datagen)")->required();
  app.add_option("--model", o.model, "so3 | lstm | node")->check(CLI::IsMember({"so3", "lstm", "node"}))->capture_default_str();
  app.add_option("--out", o.out_dir, "run directory (runs/NAME)")->required();
  app.add_option("--epochs", o.epochs, "train until this many epochs are complete")->capture_default_str();
  app.add_option("--max-minutes", o.max_minutes,
                 "stop after this many minutes (0: no limit); the state is saved, --resume continues")
      ->capture_default_str();
  app.add_option("--batch", o.batch, "windows per batch")->capture_default_str();
  app.add_option("--seq-len", o.seq_len, "frames per training window (>= 3)")->capture_default_str();
  app.add_option("--lr", o.lr, "Adam learning rate")->capture_default_str();
  app.add_option("--weight-decay", o.weight_decay, "Adam weight decay (L2)")->capture_default_str();
  app.add_option("--grad-clip", o.grad_clip, "clip the global gradient norm to this")->capture_default_str();
  app.add_option("--threads", o.threads, "CPU threads for LibTorch (0: its default)")->capture_default_str();
  app.add_option("--device", o.device, "cpu | cuda")->check(CLI::IsMember({"cpu", "cuda"}))->capture_default_str();
  app.add_option("--seed", o.seed, "seed of the split, the initial weights and the shuffles")->capture_default_str();
  app.add_flag("--resume", o.resume, "continue the run in --out exactly where it stopped");
  app.add_option("--loss-preset", o.loss_preset,
                 "all | dyn | dyn-ae | dyn-latent (the paper's ablations); default all for so3, dyn-ae for baselines")
      ->check(CLI::IsMember({"all", "dyn", "dyn-ae", "dyn-latent"}));
  app.add_option("--w-ae", o.w_ae, "weight of L_ae (overrides the preset)");
  app.add_option("--w-dyn", o.w_dyn, "weight of L_dyn (overrides the preset)");
  app.add_option("--w-latent-r", o.w_latent_r, "weight of L_latent,R (overrides the preset; so3 only)");
  app.add_option("--w-latent-pi", o.w_latent_pi, "weight of L_latent,Pi (overrides the preset; so3 only)");
  app.add_option("--substeps", o.substeps, "RK4 steps per frame interval dt (so3, node)")->capture_default_str();
  app.add_option("--checkpoint-minutes", o.checkpoint_minutes,
                 "also write checkpoint_last.pt inside an epoch every this many minutes (0: every batch)")
      ->capture_default_str();
  app.add_option("--max-bad-batches", o.max_bad_batches,
                 "stop with an error after this many consecutive batches with a non-finite loss or gradient")
      ->capture_default_str();
  bool quiet = false;
  app.add_flag("--quiet", quiet, "no progress bar");
  CLI11_PARSE(app, argc, argv);
  o.progress = !quiet;
  try {
    rbd::trainer::run_training(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-train: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
