// The baselines given N observed frames (models.h predict_observed) and
// their training on a held so3 encoder (baseline.h): each model's state from
// N frames does what its documentation says, the held networks stay the
// source's bit for bit while the dynamics learn, no stored state reaches the
// trained weights, bad sources and options are refused, and rbd-eval scores
// the frames after the N observed ones.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

#include "baseline.h"
#include "eval.h"
#include "models.h"
#include "so3_torch.h"
#include "train.h"
#include "trainer_run_fixture.h"
#include "trainer_test_data.h"

namespace {
namespace fs = std::filesystem;
namespace tr = rbd::trainer;
using torch::Tensor;

// Random rotations (B, 3, 3).
Tensor random_rotations(std::int64_t B) { return tr::s2s2_to_rotation(torch::randn({B, 6})); }

double max_abs(const Tensor& t) { return t.abs().max().item<double>(); }

TEST(PredictObserved, So3IsItsStateFit) {
  torch::manual_seed(3);
  auto model = tr::make_model(tr::ModelKind::kSo3, 1e-2, 1);
  const Tensor R0 = random_rotations(2);
  const Tensor R1 = tr::s2s2_to_rotation(tr::rotation_to_s2s2(R0) + 0.02 * torch::randn({2, 6}));
  const Tensor R_obs = torch::cat({R0.unsqueeze(1), model->predict(R0, R1, 7).inertial_R_body}, 1);  // 8 frames
  torch::NoGradGuard no_grad;
  EXPECT_TRUE(torch::equal(model->predict_observed(R_obs, 5), tr::predict_after_fit(*model, R_obs, 5)));
}

TEST(PredictObserved, LstmReadsEveryObservedFrame) {
  torch::manual_seed(4);
  auto lstm = tr::make_model(tr::ModelKind::kLstm, 1e-2, 1);
  torch::NoGradGuard no_grad;
  const Tensor R_obs = tr::s2s2_to_rotation(torch::randn({3, 6, 6}));
  const Tensor out = lstm->predict_observed(R_obs, 4);
  ASSERT_EQ(out.sizes(), (std::vector<std::int64_t>{3, 4, 3, 3}));
  // Orthonormal outputs.
  const Tensor RtR = torch::matmul(out.transpose(-1, -2), out);
  EXPECT_LT(max_abs(RtR - torch::eye(3)), 1e-5);
  // The oldest frame changes the prediction through the warm-up, for that trajectory only.
  Tensor changed = R_obs.clone();
  changed[1][0] = random_rotations(1)[0];
  const Tensor out_changed = lstm->predict_observed(changed, 4);
  EXPECT_GT(max_abs(out_changed[1] - out[1]), 1e-6);
  EXPECT_TRUE(torch::equal(out_changed[0], out[0]));
  EXPECT_TRUE(torch::equal(out_changed[2], out[2]));
  EXPECT_THROW(lstm->predict_observed(R_obs.narrow(1, 0, 2), 4), c10::Error);  // N >= 3
}

TEST(PredictObserved, NodeFitFindsItsOwnTrajectoryAndAveragesNoise) {
  torch::manual_seed(5);
  auto node = tr::make_model(tr::ModelKind::kNode, 1e-2, 1);
  torch::NoGradGuard no_grad;
  for (auto& p : node->named_parameters()) {
    if (p.key() == "fc3.weight") p.value().mul_(0.2);  // a flow as gentle as a learned one
  }
  const std::int64_t B = 4, N = 12, H = 6;
  // A trajectory of the node's own flow: frames 0 .. N+H-1 from the state
  // (z(R0), z(R1) - z(R0)).
  const Tensor R0 = random_rotations(B);
  const Tensor R1 = tr::s2s2_to_rotation(tr::rotation_to_s2s2(R0) + 0.05 * torch::randn({B, 6}));
  const Tensor clean = torch::cat({R0.unsqueeze(1), node->predict(R0, R1, N + H - 1).inertial_R_body}, 1);
  const Tensor truth = clean.narrow(1, N, H);
  const auto error = [&](const Tensor& R) { return (R - truth).pow(2).sum({2, 3}).mean().item<double>(); };
  EXPECT_LT(error(node->predict_observed(clean.narrow(1, 0, N), H)), 1e-6) << "the fit recovers the trajectory it saw";
  // With noise on every seen frame, the fit over N frames predicts better
  // than the two-frame state of the last two frames.
  const Tensor noisy = tr::s2s2_to_rotation(tr::rotation_to_s2s2(clean.narrow(1, 0, N)) + 0.02 * torch::randn({B, N, 6}));
  const double fitted = error(node->predict_observed(noisy, H));
  const double two = error(node->predict(noisy.select(1, N - 2), noisy.select(1, N - 1), H).inertial_R_body);
  EXPECT_LT(fitted, 0.5 * two) << "fitted " << fitted << ", two frames " << two;
}

TEST(PredictObserved, NodeGradientReachesTheNetworkNotTheFit) {
  torch::manual_seed(6);
  auto node = tr::make_model(tr::ModelKind::kNode, 1e-2, 1);
  const Tensor R_obs = tr::s2s2_to_rotation(torch::randn({2, 5, 6}));
  node->predict_observed(R_obs, 3).pow(2).sum().backward();
  double dynamics_grad = 0.0, held_grad = 0.0;
  for (const auto& p : node->named_parameters()) {
    if (!p.value().grad().defined()) continue;
    const double g = p.value().grad().abs().sum().item<double>();
    (p.key().rfind("fc", 0) == 0 ? dynamics_grad : held_grad) += g;
  }
  EXPECT_GT(dynamics_grad, 0.0);
  EXPECT_EQ(held_grad, 0.0) << "the encoder and decoder are not on the path from the given attitudes";
}

class BaselineRuns : public rbd_test::TrainerRunTest {
 protected:
  BaselineRuns() : TrainerRunTest("rbd_baseline_runs_") {}

  // A tiny so3 run on `data` (one epoch).
  std::string so3_run(const std::string& data, const std::string& name) {
    tr::TrainOptions o = options(data, root_ + "/" + name);
    o.epochs = 1;
    o.batch = 8;
    o.seq_len = 6;
    o.curve_minutes = 0.0;
    tr::run_training(o);
    return o.out_dir;
  }

  tr::BaselineOptions baseline(const std::string& source, const std::string& name, const std::string& model) const {
    tr::BaselineOptions o;
    o.source_run = source;
    o.out_dir = root_ + "/" + name;
    o.model = model;
    o.observe = 5;
    o.horizon = 4;
    o.batch = 4;
    o.max_steps = 3;
    o.minutes = 10.0;
    o.curve_minutes = 10.0;  // a point at the first step and the last
    o.threads = 1;
    o.progress = false;
    return o;
  }
};

std::map<std::string, std::vector<float>> with_prefix(const std::map<std::string, std::vector<float>>& all,
                                                      const std::string& prefix) {
  std::map<std::string, std::vector<float>> out;
  for (const auto& [k, v] : all) {
    if (k.rfind(prefix, 0) == 0) out[k] = v;
  }
  return out;
}

TEST_F(BaselineRuns, HoldTheSourceNetworksLearnTheDynamicsAndEvaluateAfterNFrames) {
  const std::string data = root_ + "/data";
  rbd_test::write_tiny_dataset(data);
  const std::string source = so3_run(data, "so3");
  const auto source_tensors = tr::read_checkpoint_tensors(source + "/checkpoint_last.pt");
  for (const char* model : {"lstm", "node"}) {
    SCOPED_TRACE(model);
    tr::BaselineOptions o = baseline(source, std::string(model) + "-1", model);
    o.max_steps = 1;
    tr::run_baseline_training(o);
    o = baseline(source, std::string(model) + "-3", model);
    const tr::BaselineSummary s = tr::run_baseline_training(o);
    EXPECT_EQ(s.steps, 3);
    EXPECT_TRUE(std::isfinite(s.best_val_loss));
    const auto one = tr::read_checkpoint_tensors(root_ + "/" + model + "-1/checkpoint_last.pt");
    const auto three = tr::read_checkpoint_tensors(o.out_dir + "/checkpoint_last.pt");
    for (const char* held : {"encoder.", "decoder."}) {
      EXPECT_EQ(with_prefix(three, held), with_prefix(source_tensors, held)) << held << " held at the source's";
      EXPECT_FALSE(with_prefix(three, held).empty());
    }
    const std::string dynamics = std::string(model) == "lstm" ? "lstm." : "fc1.";
    EXPECT_NE(with_prefix(three, dynamics), with_prefix(one, dynamics)) << "the dynamics learn";
    for (const char* f : {"config.json", "split.json", "checkpoint_last.pt", "checkpoint_best.pt", "learning_curve.jsonl"}) {
      EXPECT_TRUE(fs::exists(o.out_dir + "/" + f)) << f;
    }
    std::ifstream curve(o.out_dir + "/learning_curve.jsonl");
    std::string line;
    int lines = 0;
    while (std::getline(curve, line)) {
      const auto j = nlohmann::json::parse(line);
      EXPECT_TRUE(j.contains("loss_val") && j.contains("att_enc_median_deg")) << line;
      ++lines;
    }
    EXPECT_EQ(lines, 2) << "a point at the first step and one where the run stopped";

    // rbd-eval after 5 observed frames: frames 5 .. 8 scored, against holding frame 4.
    tr::EvalOptions e;
    e.run_dir = o.out_dir;
    e.horizon = 4;
    e.observed = 5;
    e.threads = 1;
    e.progress = false;
    const tr::EvalReport r = tr::run_evaluation(e);
    EXPECT_EQ(r.observed, 5);
    EXPECT_EQ(r.per_step_mean_x1e3.size(), 4u);
    EXPECT_GT(r.hold_pixel_mse_x1e3_mean, 0.0);
    EXPECT_TRUE(std::isfinite(r.pixel_mse_x1e3_mean));
    e.observed = 13;  // 13 + 4 frames: more than the 16 the trajectories have
    EXPECT_THROW(tr::run_evaluation(e), std::runtime_error);
  }

  // --resume continues to max_steps with the same options, and refuses others.
  tr::BaselineOptions more = baseline(source, "lstm-3", "lstm");
  more.resume = true;
  more.max_steps = 5;
  EXPECT_EQ(tr::run_baseline_training(more).steps, 5);
  more.lr = 1e-2;
  EXPECT_THROW(tr::run_baseline_training(more), std::runtime_error);
  EXPECT_THROW(tr::run_baseline_training(baseline(source, "lstm-3", "lstm")), std::runtime_error) << "run exists";
}

TEST_F(BaselineRuns, NoStoredStateReachesTheWeightsAndBadSourcesAreRefused) {
  const std::string data = root_ + "/data";
  rbd_test::write_tiny_dataset(data);
  const std::string source = so3_run(data, "so3");
  // The same source with the dataset's stored states (quat, pi, omega) and
  // its true J replaced by others; the images stay.
  const std::string scrambled_data = root_ + "/scrambled", scrambled_source = root_ + "/so3-scrambled";
  fs::copy(data, scrambled_data);
  {
    rbd_test::TinyDataset other;
    other.seed = 99;  // other states, the same shapes
    other.J[0] = 2.5;
    rbd_test::write_tiny_dataset(root_ + "/other", other);
    for (const char* name : {"quat.npy", "pi.npy", "omega.npy"}) {
      fs::remove(scrambled_data + "/" + name);
      fs::copy_file(root_ + "/other/" + name, scrambled_data + "/" + name);
    }
    nlohmann::json meta = nlohmann::json::parse(std::ifstream(scrambled_data + "/meta.json"));
    meta["J"] = nlohmann::json::parse(std::ifstream(root_ + "/other/meta.json")).at("J");
    std::ofstream(scrambled_data + "/meta.json") << meta.dump(2);
  }
  fs::copy(source, scrambled_source);
  {
    nlohmann::json config = nlohmann::json::parse(std::ifstream(scrambled_source + "/config.json"));
    config["data"] = scrambled_data;
    std::ofstream(scrambled_source + "/config.json") << config.dump(2);
  }
  for (const char* model : {"lstm", "node"}) {
    SCOPED_TRACE(model);
    tr::run_baseline_training(baseline(source, std::string(model) + "-a", model));
    tr::run_baseline_training(baseline(scrambled_source, std::string(model) + "-b", model));
    for (const char* which : {"last", "best"}) {
      EXPECT_EQ(tr::read_checkpoint_tensors(root_ + "/" + model + "-a/checkpoint_" + which + ".pt"),
                tr::read_checkpoint_tensors(root_ + "/" + model + "-b/checkpoint_" + which + ".pt"))
          << which << ": the stored states and J must not reach the weights";
    }
  }

  // A diagnostic source, a baseline run as source, bad options.
  const std::string diagnostic = root_ + "/so3-diagnostic";
  fs::copy(source, diagnostic);
  {
    nlohmann::json config = nlohmann::json::parse(std::ifstream(diagnostic + "/config.json"));
    config["diagnostic"] = "supervised-encoder";
    std::ofstream(diagnostic + "/config.json") << config.dump(2);
  }
  EXPECT_THROW(tr::run_baseline_training(baseline(diagnostic, "from-diagnostic", "lstm")), std::runtime_error);
  EXPECT_THROW(tr::run_baseline_training(baseline(root_ + "/lstm-a", "from-lstm", "lstm")), std::runtime_error);
  tr::BaselineOptions bad = baseline(source, "bad", "lstm");
  bad.observe = 14;  // 14 + 4 > 16 frames
  EXPECT_THROW(tr::run_baseline_training(bad), std::runtime_error);
  bad = baseline(source, "bad", "hgn");
  EXPECT_THROW(tr::run_baseline_training(bad), std::runtime_error);
  EXPECT_FALSE(fs::exists(root_ + "/bad")) << "a refused run writes nothing";
}

}  // namespace
