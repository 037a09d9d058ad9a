// rbd-train: train the paper's model (so3) or a baseline (lstm, node, hgn) on a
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
      "  hgn   Hamiltonian Generative Network baseline (its own VAE latent, learned H, leapfrog)\n"
      "Writes <out>/config.json, split.json, checkpoint_{last,best}.pt, metrics.jsonl, learning_curve.jsonl."};
  app.add_option("--data", o.data_dir, "dataset directory (data/NAME, written by rbd-datagen)")->required();
  app.add_option("--model", o.model, "so3 | lstm | node | hgn")
      ->check(CLI::IsMember({"so3", "lstm", "node", "hgn"}))
      ->capture_default_str();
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
                 "all | dyn | dyn-ae | dyn-latent (the paper's ablations); default all for so3, dyn-ae for lstm/node; "
                 "not for hgn")
      ->check(CLI::IsMember({"all", "dyn", "dyn-ae", "dyn-latent"}));
  app.add_option("--w-ae", o.w_ae, "weight of L_ae (overrides the preset)");
  app.add_option("--w-dyn", o.w_dyn, "weight of L_dyn (overrides the preset)");
  app.add_option("--w-latent-r", o.w_latent_r, "weight of L_latent,R (overrides the preset; so3 only)");
  app.add_option("--w-latent-pi", o.w_latent_pi, "weight of L_latent,Pi (overrides the preset; so3 only)");
  app.add_option("--w-spread", o.w_spread,
                 "weight of the spread prior ||mean R_ae||_F^2 against a collapsed latent (default 0)");
  app.add_option("--w-rotate", o.w_rotate,
                 "weight of the in-plane rotation term: encode(image turned by phi) = R_z(phi) encode(image) "
                 "(default 0)");
  app.add_option("--w-consensus", o.w_consensus,
                 "weight of the consensus term: every frame against the window's best rollout from one of its "
                 "frame pairs (so3 only; default 0)");
  app.add_option("--w-conservation", o.w_conservation,
                 "weight of the conservation term: inertial angular momentum and energy constant over the window "
                 "(so3 only; default 0)");
  app.add_option("--w-fit", o.w_fit,
                 "weight of the fit term: every frame against the torque-free trajectory fitted to its whole "
                 "window (so3 only; default 0)");
  app.add_option("--schedule", o.schedule,
                 "curriculum: stages 'until=WINDOWS,seq=K,ae=W,dyn=W,latent_r=W,latent_pi=W,spread=W,rotate=W,consensus=W,conservation=W,fit=W,chart=W,roll=K,stride=S,fit_scale=C,lr=X;...' "
                 "(docs/training.md); replaces --loss-preset and --w-*");
  app.add_option("--lr-inertia", o.lr_inertia, "Adam learning rate of J (so3); 0: --lr")->capture_default_str();
  app.add_option("--chart", o.chart,
                 "rbd-chart's chart.npy: attitudes per frame computed from the images alone (no labels), for the "
                 "schedule's chart term (chart=W)")
      ->check(CLI::ExistingFile);
  app.add_option("--diagnostic", o.diagnostic,
                 "a reference run that reads the TRUTH: supervised-encoder | supervised-decoder (trained against "
                 "the true attitudes) or true-inertia (J fixed at the true inertia, the normal losses); for "
                 "reference curves only; rbd-export and ./rbd reproduce refuse such runs")
      ->check(CLI::IsMember({"supervised-encoder", "supervised-decoder", "true-inertia"}));
  app.add_option("--init-from", o.init_from,
                 "start from the weights (networks, J) of this run directory's checkpoint_last.pt, with a fresh "
                 "optimiser and window count; a run started from a diagnostic run is marked diagnostic too");
  app.add_option("--init-inertia-from", o.init_inertia_from,
                 "start J (so3) at the J of this model file (.rbdm), still learned; after --init-from, which it "
                 "overrides for J only. For a run on rbd-relabel's chart of that model (docs/training.md)")
      ->check(CLI::ExistingFile);
  auto* curve = app.add_option_group("Learning curve", "validation figures against the truth while training "
                                                       "(learning_curve.jsonl; never used by a loss)");
  curve->add_option("--curve-minutes", o.curve_minutes, "a point every this many minutes of training (0: none)")
      ->capture_default_str();
  curve->add_option("--curve-trajectories", o.curve_trajectories, "validation trajectories scored per point")
      ->capture_default_str();
  curve->add_option("--curve-horizon", o.curve_horizon, "predicted frames scored per trajectory")
      ->capture_default_str();
  app.add_option("--substeps", o.substeps, "integration steps per frame interval dt (so3, node: RK4; hgn: leapfrog)")
      ->capture_default_str();
  app.add_option("--encoder-width", o.encoder_width,
                 "multiplies the encoder's convolution channels and first dense layer (1: the paper's encoder)")
      ->capture_default_str();
  app.add_option("--checkpoint-minutes", o.checkpoint_minutes,
                 "also write checkpoint_last.pt inside an epoch every this many minutes (0: every batch)")
      ->capture_default_str();
  app.add_option("--max-bad-batches", o.max_bad_batches,
                 "stop with an error after this many consecutive batches with a non-finite loss or gradient")
      ->capture_default_str();
  app.add_option("--micro-batches", o.micro_batches,
                 "process each batch in this many parts, adding their gradients (BatchNorm statistics per part)")
      ->capture_default_str();
  bool quiet = false;
  app.add_flag("--quiet", quiet, "no progress bar");
  // Scale-out (docs/scale-out.md); WORLD_SIZE, RANK, MASTER_ADDR and
  // MASTER_PORT give the defaults.
  rbd::trainer::GroupOptions group;
  std::string master;
  try {
    rbd::trainer::group_options_from_environment(&group);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-train: error: %s\n", e.what());
    return 2;
  }
  auto* scale = app.add_option_group("Scale-out", "data-parallel training over a c10d Gloo process group");
  scale->add_option("--world-size", group.world_size, "number of processes (env WORLD_SIZE)")->capture_default_str();
  scale->add_option("--rank", group.rank, "this process, 0 .. world-size - 1; rank 0 writes the run (env RANK)")
      ->capture_default_str();
  scale->add_option("--master", master, "HOST:PORT of rank 0's rendezvous (env MASTER_ADDR, MASTER_PORT; default " +
                                            group.master_addr + ":" + std::to_string(group.master_port) + ")");
  scale->add_option("--dist-timeout", o.dist_timeout_seconds,
                    "seconds to wait for the other ranks at the rendezvous and in each all-reduce")
      ->capture_default_str();
  scale->add_option("--step-log", o.step_log, "append one line per step with a hash of the whole model");
  CLI11_PARSE(app, argc, argv);
  o.progress = !quiet;
  if (!master.empty()) {
    const std::size_t colon = master.rfind(':');
    if (colon == std::string::npos || colon == 0 || colon + 1 == master.size()) {
      std::fprintf(stderr, "rbd-train: error: --master must be HOST:PORT, got '%s'\n", master.c_str());
      return 2;
    }
    group.master_addr = master.substr(0, colon);
    try {
      group.master_port = std::stoi(master.substr(colon + 1));
    } catch (const std::exception&) {
      std::fprintf(stderr, "rbd-train: error: --master %s: the port is not a number\n", master.c_str());
      return 2;
    }
  }
  o.world_size = group.world_size;
  o.rank = group.rank;
  o.master_addr = group.master_addr;
  o.master_port = group.master_port;
  try {
    rbd::trainer::run_training(o);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-train: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
