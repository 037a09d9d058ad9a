// The HGN baseline (hgn.h): Hamilton's equations with the right signs, the
// leapfrog integrator against a closed-form solution, gradients that reach
// the Hamiltonian network through the integrator, training on a tiny
// dataset, and rbd-train --model hgn / --resume / rbd-eval end to end.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>
#include <string>
#include <vector>

#include "eval.h"
#include "hgn.h"
#include "run_io.h"
#include "train.h"
#include "trainer_run_fixture.h"
#include "trainer_test_data.h"

namespace {
namespace fs = std::filesystem;
namespace tr = rbd::trainer;
using torch::Tensor;

double max_abs(const Tensor& t) { return t.abs().max().item<double>(); }

// H = |p|^2 / (2m) + k |q|^2 / 2: q(t) = q0 cos wt + p0/(m w) sin wt,
// p(t) = -m w q0 sin wt + p0 cos wt, w = sqrt(k/m). With the signs of
// Hamilton's equations swapped, q(t) would be q0 cos wt - p0/(m w) sin wt.
TEST(HgnDynamics, LeapfrogFollowsTheHarmonicOscillator) {
  constexpr double m = 0.5, k = 2.0, h = 0.02;
  constexpr int steps = 100;  // t = 2
  const double w = std::sqrt(k / m), t = h * steps;
  const tr::HamiltonianFn H = [](const Tensor& q, const Tensor& p) {
    return (p.pow(2).sum(1) / (2.0 * m) + 0.5 * k * q.pow(2).sum(1));
  };
  const Tensor q0 = torch::tensor({{1.0, -0.5}, {0.2, 0.8}}, torch::kFloat64);
  const Tensor p0 = torch::tensor({{0.3, 1.0}, {-1.2, 0.1}}, torch::kFloat64);
  Tensor q = q0, p = p0;
  const Tensor E0 = H(q0, p0);
  double energy_drift = 0.0;
  for (int i = 0; i < steps; ++i) {
    std::tie(q, p) = tr::leapfrog_step(H, q, p, h);
    energy_drift = std::max(energy_drift, max_abs((H(q, p) - E0) / E0));
  }
  const Tensor q_exact = q0 * std::cos(w * t) + p0 / (m * w) * std::sin(w * t);
  const Tensor p_exact = -m * w * q0 * std::sin(w * t) + p0 * std::cos(w * t);
  const Tensor q_swapped = q0 * std::cos(w * t) - p0 / (m * w) * std::sin(w * t);
  ASSERT_GT(max_abs(q_exact - q_swapped), 0.5) << "the test cannot tell the sign convention apart";
  EXPECT_LT(max_abs(q - q_exact), 2e-3);
  EXPECT_LT(max_abs(p - p_exact), 2e-3);
  // Second order: the energy error of Stormer-Verlet stays O(h^2), no drift.
  EXPECT_LT(energy_drift, 2e-3);
}

// The vector field of the network's H against central differences of H:
// dq/dt = +dH/dp and dp/dt = -dH/dq, with and without gradient mode.
TEST(HgnDynamics, VectorFieldIsHamiltonsEquationsOfTheNetwork) {
  torch::manual_seed(11);
  tr::HgnModel model(0.01, 1);
  model.to(torch::kFloat64);
  const tr::HamiltonianFn H = [&](const Tensor& q, const Tensor& p) { return model.hamiltonian(q, p); };
  const Tensor q = torch::randn({2, tr::kHgnLatentChannels, 4, 4}, torch::kFloat64);
  const Tensor p = torch::randn({2, tr::kHgnLatentChannels, 4, 4}, torch::kFloat64);
  const auto [dq_dt, dp_dt] = tr::hamiltonian_vector_field(H, q, p);
  ASSERT_EQ(dq_dt.sizes(), q.sizes());
  ASSERT_EQ(dp_dt.sizes(), p.sizes());
  {
    torch::NoGradGuard no_grad;  // the evaluation's path
    const auto [dq_eval, dp_eval] = tr::hamiltonian_vector_field(H, q, p);
    EXPECT_LT(max_abs(dq_eval - dq_dt), 1e-12);
    EXPECT_LT(max_abs(dp_eval - dp_dt), 1e-12);
  }
  // Two leapfrog steps in gradient mode equal those of the evaluation: after
  // the first step p depends on q, and a derivative at q that followed that
  // path would be a total, not the partial one.
  {
    const Tensor q_leaf = q.clone().requires_grad_(true), p_leaf = p.clone().requires_grad_(true);
    const auto [q1, p1] = tr::leapfrog_step(H, q_leaf, p_leaf, 0.1);
    const auto [q2, p2] = tr::leapfrog_step(H, q1, p1, 0.1);
    torch::NoGradGuard no_grad;
    const auto [r1, s1] = tr::leapfrog_step(H, q, p, 0.1);
    const auto [r2, s2] = tr::leapfrog_step(H, r1, s1, 0.1);
    EXPECT_LT(max_abs(q2 - r2), 1e-10);
    EXPECT_LT(max_abs(p2 - s2), 1e-10);
  }
  torch::NoGradGuard no_grad;
  const double eps = 1e-6;
  const Tensor flat_q = q.flatten(), flat_p = p.flatten();
  double scale = 0.0;
  for (std::int64_t i : {0, 7, 300, 511}) {  // both samples of the batch
    for (const bool in_q : {true, false}) {
      Tensor plus = (in_q ? flat_q : flat_p).clone(), minus = plus.clone();
      plus[i] += eps;
      minus[i] -= eps;
      const Tensor Hp = in_q ? H(plus.view_as(q), p) : H(q, plus.view_as(p));
      const Tensor Hm = in_q ? H(minus.view_as(q), p) : H(q, minus.view_as(p));
      const double fd = ((Hp - Hm).sum() / (2.0 * eps)).item<double>();
      const double field = in_q ? dp_dt.flatten()[i].item<double>() : dq_dt.flatten()[i].item<double>();
      const double expected = in_q ? -fd : fd;
      scale = std::max(scale, std::abs(fd));
      EXPECT_NEAR(field, expected, 1e-5 * std::max(1.0, std::abs(fd))) << (in_q ? "dp/dt" : "dq/dt") << " at " << i;
    }
  }
  EXPECT_GT(scale, 1e-3) << "the derivatives are too small to check anything";
}

// The loss of a window reaches every parameter, the Hamiltonian network's
// through the derivatives of H inside the leapfrog steps (create_graph).
TEST(HgnDynamics, GradientsReachTheHamiltonianThroughTheIntegrator) {
  torch::manual_seed(12);
  tr::HgnModel model(0.01, 2);
  model.train();
  const Tensor windows = torch::rand({2, 4, 3, 28, 28});
  const tr::LossTerms terms = model.forward_window(windows);
  EXPECT_NEAR(terms.total.item<double>(), terms.recon.item<double>() + tr::kHgnKlWeight * terms.kl.item<double>(),
              1e-6);
  EXPECT_GT(terms.kl.item<double>(), 0.0);
  terms.total.backward();
  int hamiltonian_params = 0;
  for (const auto& p : model.named_parameters()) {
    ASSERT_TRUE(p.value().grad().defined()) << p.key() << " gets no gradient";
    EXPECT_TRUE(torch::isfinite(p.value().grad()).all().item<bool>()) << p.key();
    if (p.key().rfind("hamiltonian.", 0) == 0) {
      ++hamiltonian_params;
      EXPECT_GT(max_abs(p.value().grad()), 0.0) << p.key();
    }
  }
  EXPECT_EQ(hamiltonian_params, 7);  // 3 convolutions (weight, bias) and the linear layer (weight)
}

class HgnRuns : public rbd_test::TrainerRunTest {
 protected:
  HgnRuns() : TrainerRunTest("rbd_hgn_runs_") {}
  tr::TrainOptions options(const std::string& data, const std::string& run) const {
    tr::TrainOptions o = TrainerRunTest::options(data, run);
    o.model = "hgn";
    return o;
  }
  // Runs a command line; its exit status.
  static int run(const std::string& command) {
    const int status = std::system(command.c_str());
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
};

TEST_F(HgnRuns, LossFallsOnTinyDatasetAndPredictsFrames) {
  rbd_test::TinyDataset spec;
  spec.n = 6;  // 4 training trajectories
  spec.steps = 9;
  const std::string data = root_ + "/data";
  rbd_test::write_tiny_dataset(data, spec);
  tr::TrainOptions o = options(data, root_ + "/run");
  o.epochs = 12;
  o.batch = 4;
  o.seq_len = 4;  // 7 windows per trajectory, 7 steps per epoch: 84 steps
  o.lr = 3e-3;
  const tr::TrainSummary s = tr::run_training(o);
  ASSERT_EQ(s.train.size(), 12u);
  const double first = s.train.front().total, last = s.train.back().total;
  std::printf("hgn: train loss %.4g -> %.4g (factor %.1f), recon %.4g -> %.4g, kl %.4g -> %.4g, %.1f windows/s\n",
              first, last, first / last, s.train.front().recon, s.train.back().recon, s.train.front().kl,
              s.train.back().kl, s.windows_per_second);
  // The linear decoder starts near a black image, already a fair guess on
  // these dark frames; the loss of the first epoch is about that error.
  EXPECT_GT(first / last, 3.0) << "84 steps should cut the loss (mostly the pixel MSE) by more than 3x";
  EXPECT_GT(s.train.back().kl, 0.0);

  // The trained model's predictions: (B, n, 3, 28, 28), finite.
  const tr::RunConfig config = tr::read_run_config(o.out_dir);
  auto model = tr::load_hgn_model(config, o.out_dir + "/checkpoint_last.pt", torch::kCPU);
  model->eval();
  torch::NoGradGuard no_grad;
  const tr::Dataset dataset(data);
  const Tensor frames = tr::load_frames(dataset, {{0, 0}, {3, 2}, {5, 0}}, 8, torch::kCPU);  // (3, 8, 3, 28, 28)
  const Tensor pred = model->predict_frames(frames.select(1, 0), frames.select(1, 1), 7);
  EXPECT_EQ(pred.sizes(), (std::vector<int64_t>{3, 7, 3, 28, 28}));
  EXPECT_TRUE(torch::isfinite(pred).all().item<bool>());
  // It draws the blobs: well below the error of predicting black frames.
  const Tensor target = frames.narrow(1, 1, 7);
  const double trained_mse = (pred.clamp(0.0, 1.0) - target).pow(2).mean().item<double>();
  const double black_mse = target.pow(2).mean().item<double>();
  std::printf("hgn: predicted frames 1..7: pixel MSE %.4g (black frames: %.4g)\n", trained_mse, black_mse);
  EXPECT_LT(trained_mse, 0.5 * black_mse);

  // The latent losses and presets do not apply to hgn.
  tr::TrainOptions preset = options(data, root_ + "/preset");
  preset.loss_preset = "dyn";
  try {
    tr::run_training(preset);
    FAIL() << "--loss-preset was accepted for hgn";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("--model hgn has its own loss"), std::string::npos) << e.what();
  }
}

// rbd-train --model hgn for one epoch, --resume to two, against an
// uninterrupted run (bitwise, the reparameterisation noise included); then
// rbd-eval reports pixel MSE and null for what hgn does not define.
TEST_F(HgnRuns, TrainResumeAndEvaluateWithTheTools) {
  rbd_test::TinyDataset spec;
  spec.n = 6;
  spec.steps = 7;
  const std::string data = root_ + "/data";
  rbd_test::write_tiny_dataset(data, spec);
  tr::TrainOptions o = options(data, root_ + "/straight");
  o.epochs = 2;
  o.batch = 4;
  o.seq_len = 4;
  tr::run_training(o);
  const auto reference = tr::read_checkpoint_tensors(o.out_dir + "/checkpoint_last.pt");

  const std::string run_dir = root_ + "/tools";
  const std::string train = std::string(RBD_TRAIN_EXE) + " --data " + data + " --out " + run_dir +
                            " --model hgn --batch 4 --seq-len 4 --threads 1 --seed 0 --quiet";
  ASSERT_EQ(run(train + " --epochs 1 2>/dev/null"), 0);
  const auto after_one = tr::read_checkpoint_tensors(run_dir + "/checkpoint_last.pt");
  ASSERT_EQ(run(train + " --epochs 2 --resume 2>/dev/null"), 0);
  for (const char* f : {"config.json", "split.json", "checkpoint_last.pt", "checkpoint_best.pt", "metrics.jsonl"}) {
    EXPECT_TRUE(fs::exists(run_dir + "/" + f)) << f;
  }
  const auto resumed = tr::read_checkpoint_tensors(run_dir + "/checkpoint_last.pt");
  ASSERT_EQ(resumed.size(), reference.size());
  bool changed = false;
  for (const auto& [name, values] : reference) {
    ASSERT_TRUE(resumed.count(name)) << name;
    EXPECT_EQ(values, resumed.at(name)) << name << " differs after --resume";
    if (after_one.at(name) != values) changed = true;
  }
  EXPECT_TRUE(changed) << "epoch 2 changed nothing, so the comparison proves nothing";
  {
    std::ifstream in(run_dir + "/metrics.jsonl");
    std::string line;
    int lines = 0;
    while (std::getline(in, line)) {
      const auto j = nlohmann::json::parse(line);
      EXPECT_EQ(j.at("epoch").get<int>(), ++lines);
      for (const char* key : {"total", "recon", "kl", "dyn"}) EXPECT_TRUE(j.at("train").contains(key)) << key;
      EXPECT_FALSE(j.at("train").contains("latent_r"));
      EXPECT_FALSE(j.contains("J_principal_moments"));
    }
    EXPECT_EQ(lines, 2);
    std::ifstream config_in(run_dir + "/config.json");
    const auto config = nlohmann::json::parse(config_in);
    EXPECT_EQ(config.at("model"), "hgn");
    EXPECT_EQ(config.at("loss_weights").at("kl").get<double>(), tr::kHgnKlWeight);
  }

  const std::string report = root_ + "/report.json";
  ASSERT_EQ(run(std::string(RBD_EVAL_EXE) + " --run " + run_dir + " --split train --horizon 5 --threads 1 --json " +
                report + " > " + root_ + "/eval.txt 2>&1"),
            0);
  std::ifstream in(report);
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("model"), "hgn");
  EXPECT_EQ(j.at("horizon"), 5);
  const double mse = j.at("pixel_mse_x1e3").at("mean").get<double>();
  EXPECT_TRUE(std::isfinite(mse) && mse > 0.0) << mse;
  EXPECT_EQ(j.at("per_step_pixel_mse_x1e3").at("t"), (std::vector<int>{2, 3, 4, 5, 6}));
  EXPECT_TRUE(j.at("principal_moments").is_null());
  EXPECT_TRUE(j.at("latent_attitude_error_deg").is_null());
  EXPECT_TRUE(j.at("autoencoder_pixel_mse_x1e3").is_null());
  const std::string out_dir = run_dir + "/eval-train-h5";
  for (const char* f : {"per_step.csv", "per_step_mse.png", "strip.png", "report.json"}) {
    EXPECT_TRUE(fs::exists(out_dir + "/" + f)) << f;
  }
  std::ifstream text_in(root_ + "/eval.txt");
  const std::string text((std::istreambuf_iterator<char>(text_in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("not defined for hgn"), std::string::npos) << text;
}

}  // namespace
