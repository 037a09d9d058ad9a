// The learning-curve machinery and the self-supervised terms: the spread
// prior's values and sign, the curriculum's parsing and stage switching, the
// learning-curve file (points, keys, --resume), and that no ground truth
// reaches a normal run's training (a dataset with scrambled stored states and J
// gives the same model bit for bit, while a diagnostic run, which does use
// them, differs).
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdlib>
#include <iterator>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <string>
#include <tuple>
#include <vector>

#include "learning_curve.h"
#include "models.h"
#include "npy.h"
#include "schedule.h"
#include "so3_torch.h"
#include "train.h"
#include "trainer_run_fixture.h"
#include "trainer_test_data.h"

namespace {
namespace fs = std::filesystem;
namespace tr = rbd::trainer;

// ------------------------------------------------------------ schedule

TEST(Schedule, ParsesStagesAndSwitchesByWindowsSeen) {
  const auto stages = tr::parse_schedule("until=100,seq=3,ae=1,spread=0.5; until=300,ae=1,dyn=2;seq=8,latent_r=0.01,latent_pi=4", 10);
  ASSERT_EQ(stages.size(), 3u);
  EXPECT_EQ(stages[0].until_windows, 100);
  EXPECT_EQ(stages[0].seq_len, 3);
  EXPECT_EQ(stages[0].weights.ae, 1.0);
  EXPECT_EQ(stages[0].weights.spread, 0.5);
  EXPECT_EQ(stages[0].weights.dyn, 0.0);
  EXPECT_EQ(stages[1].seq_len, 10);  // the run's --seq-len by default
  EXPECT_EQ(stages[1].weights.dyn, 2.0);
  EXPECT_EQ(stages[2].until_windows, -1);
  EXPECT_EQ(stages[2].weights.latent_r, 0.01);
  EXPECT_EQ(stages[2].weights.latent_pi, 4.0);
  EXPECT_EQ(tr::stage_index(stages, 0), 0u);
  EXPECT_EQ(tr::stage_index(stages, 99), 0u);
  EXPECT_EQ(tr::stage_index(stages, 100), 1u);
  EXPECT_EQ(tr::stage_index(stages, 299), 1u);
  EXPECT_EQ(tr::stage_index(stages, 300), 2u);
  EXPECT_EQ(tr::stage_index(stages, 1000000), 2u);
}

TEST(Schedule, RefusesMalformedSchedules) {
  for (const char* bad : {"", "ae=1,until=5", "until=5,ae=1", "until=10,ae=1;until=5,ae=1;ae=1", "until=5,ae=1;foo=1",
                          "until=5,ae=1;ae=-1", "until=5,ae=x;ae=1", "seq=2,ae=1", "seq=11,ae=1", "dyn=0", "ae"}) {
    EXPECT_THROW(tr::parse_schedule(bad, 10), std::runtime_error) << bad;
  }
  for (const char* bad : {"roll=2,ae=1", "lr=0,ae=1", "lr=-1e-3,ae=1", "conservation=0", "fit=1,fit_scale=-1",
                          "fit=1,fit_starts=0", "fit=1,fit_starts=2.5", "fit=1,fit_starts=17", "fit=1,fit_norm=2"}) {
    EXPECT_THROW(tr::parse_schedule(bad, 10), std::runtime_error) << bad;
  }
  const auto fields = tr::parse_schedule("lr=2e-4,roll=5,consensus=1,conservation=0.5,fit=2", 10);
  EXPECT_EQ(fields[0].weights.fit, 2.0);
  EXPECT_EQ(fields[0].lr, 2e-4);
  EXPECT_EQ(fields[0].rollout_frames, 5);
  EXPECT_EQ(fields[0].weights.consensus, 1.0);
  EXPECT_EQ(fields[0].weights.conservation, 0.5);
  EXPECT_EQ(tr::parse_schedule("ae=1", 10)[0].lr, 0.0);  // the run's --lr
  EXPECT_EQ(tr::parse_schedule("ae=1", 10)[0].frame_stride, 1);
  EXPECT_EQ(tr::parse_schedule("stride=4,ae=1", 9)[0].frame_stride, 4);  // frames 0, 4, 8
  EXPECT_EQ(tr::parse_schedule("fit=1,fit_scale=0.5", 9)[0].fit_robust_scale, 0.5);
  EXPECT_EQ(tr::parse_schedule("fit=1", 9)[0].fit_robust_scale, 0.0);
  EXPECT_EQ(tr::parse_schedule("fit=1", 9)[0].fit_starts, 1);
  EXPECT_EQ(tr::parse_schedule("fit=1,fit_starts=4", 9)[0].fit_starts, 4);
  EXPECT_FALSE(tr::parse_schedule("fit=1", 9)[0].fit_per_motion);
  EXPECT_TRUE(tr::parse_schedule("fit=1,fit_norm=1", 9)[0].fit_per_motion);
  for (const char* bad : {"stride=0,ae=1", "stride=1.5,ae=1", "stride=5,ae=1", "seq=6,stride=3,ae=1"}) {
    EXPECT_THROW(tr::parse_schedule(bad, 9), std::runtime_error) << bad << ": fewer than 3 frames or not whole";
  }
}

// ------------------------------------------------------------ spread prior

torch::Tensor rotation_z(double angle) {
  const double c = std::cos(angle), s = std::sin(angle);
  return torch::tensor({c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0}, torch::kFloat32).view({3, 3});
}

TEST(SpreadPrior, IsThreeForACollapsedLatentZeroForABalancedOneAndFallsUnderDescent) {
  // The spread term of compute_losses, on encoder outputs replaced by hand:
  // the formula is ||mean R||_F^2 over the batch's frames.
  const torch::Tensor same = rotation_z(0.3).expand({8, 3, 3});
  EXPECT_NEAR(same.mean(0).pow(2).sum().item<double>(), 3.0, 1e-5);
  const torch::Tensor balanced = torch::stack({torch::diag(torch::tensor({1.f, 1.f, 1.f})), torch::diag(torch::tensor({1.f, -1.f, -1.f})),
                                               torch::diag(torch::tensor({-1.f, 1.f, -1.f})), torch::diag(torch::tensor({-1.f, -1.f, 1.f}))});
  EXPECT_NEAR(balanced.mean(0).pow(2).sum().item<double>(), 0.0, 1e-6);

  // Through the real model and loss: descent on the spread term alone lowers it.
  torch::manual_seed(3);
  auto model = tr::make_model(tr::ModelKind::kSo3, 0.02, 1);
  const torch::Tensor windows = torch::rand({4, 3, 3, 28, 28});
  tr::LossWeights w{0.0, 0.0, 0.0, 0.0, 1.0};
  torch::optim::SGD sgd(model->parameters(), torch::optim::SGDOptions(0.05));
  model->train();
  const double before = tr::compute_losses(*model, windows, w).spread.item<double>();
  EXPECT_GT(before, 0.05);
  for (int i = 0; i < 30; ++i) {
    sgd.zero_grad();
    const tr::LossTerms t = tr::compute_losses(*model, windows, w);
    EXPECT_NEAR(t.total.item<double>(), t.spread.item<double>(), 1e-6);
    t.total.backward();
    sgd.step();
  }
  const double after = tr::compute_losses(*model, windows, w).spread.item<double>();
  EXPECT_LT(after, 0.5 * before) << "minimising the spread term must spread the latents (a wrong sign raises it)";
}

// ------------------------------------------------------------ chart term

TEST(ChartTerm, IsTheMeanSquaredDistanceToTheChartAtTheFramesKeptAndFallsUnderDescent) {
  torch::manual_seed(11);
  auto model = tr::make_model(tr::ModelKind::kSo3, 1e-3, 1);
  model->eval();  // BatchNorm from its running statistics: encode() gives the same as inside the loss
  const std::int64_t B = 2, L = 7, S = 3;
  const torch::Tensor windows = torch::rand({B, L, 3, 28, 28});
  const torch::Tensor R_ae = model->encode(windows.flatten(0, 1)).view({B, L, 3, 3}).detach();
  tr::LossWeights w{0.0, 0.0, 0.0, 0.0};
  w.chart = 1.0;
  // The chart equal to the encoder's own attitudes costs nothing.
  EXPECT_NEAR(tr::compute_losses(*model, windows, w, true, R_ae).chart.item<double>(), 0.0, 1e-10);
  // A chart turned by a known angle about z at every frame costs ||R - Rz R||^2 = 4 (1 - cos a) per frame.
  const double a = 0.7;
  const torch::Tensor turned = torch::matmul(rotation_z(a), R_ae);
  EXPECT_NEAR(tr::compute_losses(*model, windows, w, true, turned).chart.item<double>(), 4.0 * (1.0 - std::cos(a)), 1e-5);
  // With a frame stride only frames 0, S, 2S count: a chart wrong at the other frames costs nothing.
  torch::Tensor partly = turned.clone();
  for (std::int64_t i = 0; i < L; i += S) partly.select(1, i).copy_(R_ae.select(1, i));
  w.frame_stride = S;
  EXPECT_NEAR(tr::compute_losses(*model, windows, w, true, partly).chart.item<double>(), 0.0, 1e-10);
  w.frame_stride = 1;
  EXPECT_GT(tr::compute_losses(*model, windows, w, true, partly).chart.item<double>(), 0.1);
  // Its weight without a chart is refused; without weight or chart it is 0.
  EXPECT_THROW(tr::compute_losses(*model, windows, w), c10::Error);
  w.chart = 0.0;
  w.spread = 1.0;
  EXPECT_EQ(tr::compute_losses(*model, windows, w).chart.item<double>(), 0.0);
  // Descent on the chart term brings the encoder to the chart (a wrong sign drives it away).
  w.spread = 0.0;
  w.chart = 1.0;
  model->train();
  torch::optim::Adam adam(model->parameters(), torch::optim::AdamOptions(1e-3));
  const double before = tr::compute_losses(*model, windows, w, true, turned).chart.item<double>();
  for (int i = 0; i < 40; ++i) {
    adam.zero_grad();
    const tr::LossTerms t = tr::compute_losses(*model, windows, w, true, turned);
    EXPECT_NEAR(t.total.item<double>(), t.chart.item<double>(), 1e-6);
    t.total.backward();
    adam.step();
  }
  EXPECT_LT(tr::compute_losses(*model, windows, w, true, turned).chart.item<double>(), 0.5 * before);
}

TEST(Schedule, TakesTheChartWeight) {
  const auto stages = tr::parse_schedule("until=10,chart=1,stride=10; fit=1,spread=1", 97);
  ASSERT_EQ(stages.size(), 2u);
  EXPECT_EQ(stages[0].weights.chart, 1.0);
  EXPECT_EQ(stages[0].frame_stride, 10);
  EXPECT_EQ(stages[1].weights.chart, 0.0);
}

// ------------------------------------------------------------ in-plane rotation

torch::Tensor rendered(const torch::Tensor& R) {  // (3, 3) float -> (1, 3, 28, 28) in [0,1]
  rbd::Mat3 m{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m.m[r][c] = R[r][c].item<float>();
  std::vector<std::uint8_t> hwc(28 * 28 * 3);
  rbd_test::render_axes(m, hwc.data());
  return torch::tensor(std::vector<float>(hwc.begin(), hwc.end())).view({28, 28, 3}).permute({2, 0, 1}).unsqueeze(0) / 255.0;
}

TEST(InPlaneRotation, TurnsTheImageAsTheSceneTurnsAboutTheCameraAxis) {
  // The test images put a blob at the image-plane projection of each body
  // axis with the datasets' camera convention (right = +x, down = -y), so
  // the image of R_z(phi) R must be the image of R turned by phi, and not by -phi.
  torch::manual_seed(5);
  const torch::Tensor Q = std::get<0>(torch::linalg::qr(torch::randn({3, 3})));
  const torch::Tensor R_proper = Q * torch::det(Q);  // some attitude (det +1)
  for (double phi : {0.5, -1.2, 2.5}) {
    const torch::Tensor turned = tr::rotate_images_about_camera_axis(rendered(R_proper), torch::tensor({static_cast<float>(phi)}));
    const torch::Tensor expected = rendered(tr::rotation_about_z(torch::tensor({static_cast<float>(phi)})).squeeze(0).matmul(R_proper));
    const torch::Tensor wrong = rendered(tr::rotation_about_z(torch::tensor({static_cast<float>(-phi)})).squeeze(0).matmul(R_proper));
    const double good = (turned - expected).pow(2).mean().item<double>();
    const double bad = (turned - wrong).pow(2).mean().item<double>();
    EXPECT_LT(good, 0.1 * bad) << "phi " << phi << ": turned vs R_z(phi) R " << good << ", vs R_z(-phi) R " << bad;
  }
  const torch::Tensor Rz = tr::rotation_about_z(torch::tensor({0.3f, -2.0f}));
  EXPECT_TRUE(torch::allclose(Rz.matmul(Rz.transpose(1, 2)), torch::eye(3).expand({2, 3, 3}), 1e-6, 1e-6));
  EXPECT_NEAR(Rz[0][1][0].item<double>(), std::sin(0.3), 1e-6);  // counter-clockwise about +z
}

// ------------------------------------------------------------ consensus

// exp of rotation vectors (..., 3) -> (..., 3, 3).
torch::Tensor exp_rotation(const torch::Tensor& w) {
  const torch::Tensor z = torch::zeros_like(w.select(-1, 0));
  const torch::Tensor x = w.select(-1, 0), y = w.select(-1, 1), k = w.select(-1, 2);
  std::vector<std::int64_t> shape(w.sizes().begin(), w.sizes().end() - 1);
  shape.push_back(3);
  shape.push_back(3);
  return torch::linalg::matrix_exp(torch::stack({z, -k, y, k, z, -x, -y, x, z}, -1).view(shape));
}

// A window that the model's own dynamics generate: frames 0, 1 given, 2 .. L-1
// rolled out from them (consistent up to the two-frame estimate of Omega).
// Frames `stride` dt apart (about 6 stride degrees per frame).
torch::Tensor consistent_window(tr::SequenceModel& model, std::int64_t L, std::int64_t stride = 1) {
  torch::manual_seed(11);
  const torch::Tensor Q = std::get<0>(torch::linalg::qr(torch::randn({3, 3})));
  const torch::Tensor R0 = (Q * torch::det(Q)).unsqueeze(0);
  const torch::Tensor omega_body = torch::tensor({{40.0f, -90.0f, 60.0f}});  // rad/s, about 6 deg per dt
  const torch::Tensor R1 = R0.matmul(exp_rotation(omega_body * (model.dt() * static_cast<double>(stride))));
  const torch::Tensor rest = model.predict(R0, R1, L - 1, stride).inertial_R_body;  // frames 1 .. L-1
  return torch::cat({R0.unsqueeze(1), rest}, 1).detach();                   // (1, L, 3, 3)
}

TEST(Consensus, IsZeroOnAConsistentWindowAndPullsAnOutlierToTheOthersTrajectory) {
  torch::manual_seed(3);
  auto model = tr::make_model(tr::ModelKind::kSo3, 1e-3, 1);
  const std::int64_t L = 10;
  const torch::Tensor clean = consistent_window(*model, L);
  EXPECT_LT(tr::consensus_loss(*model, clean).item<double>(), 1e-3);
  // Frame 0 replaced by an attitude far from it: latent_r would roll every
  // frame out from the outlier; the consensus keeps the other frames' trajectory.
  const torch::Tensor far = tr::rotation_about_z(torch::tensor({2.0f})).matmul(clean.select(1, 0));
  torch::Tensor R_ae = clean.clone();
  R_ae.select(1, 0).copy_(far);
  R_ae.requires_grad_(true);
  const torch::Tensor loss = tr::consensus_loss(*model, R_ae);
  const double outlier_alone = (far - clean.select(1, 0)).pow(2).sum().item<double>() / L;
  EXPECT_NEAR(loss.item<double>(), outlier_alone, 0.02 * outlier_alone);
  loss.backward();
  const torch::Tensor g = R_ae.grad();
  // Descent moves the outlier towards the true frame 0.
  const torch::Tensor stepped = far - 0.1 * g.select(1, 0);
  EXPECT_LT((stepped - clean.select(1, 0)).pow(2).sum().item<double>(),
            (far - clean.select(1, 0)).pow(2).sum().item<double>());
  // The backward half of the hypotheses: an outlier at the last frame is
  // ignored as well, and so is one in the middle.
  for (std::int64_t t : {L - 1, L / 2}) {
    torch::Tensor R = clean.clone();
    R.select(1, t).copy_(tr::rotation_about_z(torch::tensor({2.0f})).matmul(clean.select(1, t)));
    const double alone = (R.select(1, t) - clean.select(1, t)).pow(2).sum().item<double>() / L;
    EXPECT_NEAR(tr::consensus_loss(*model, R).item<double>(), alone, 0.02 * alone) << "outlier at frame " << t;
  }
}

// ------------------------------------------------------------ conservation

TEST(Conservation, HoldsOnTorqueFreeMotionAndBreaksOnAFoldAWrongJOrAForcedSpin) {
  torch::manual_seed(3);
  auto model = tr::make_model(tr::ModelKind::kSo3, 1e-3, 1);
  const std::int64_t L = 40;
  const torch::Tensor clean = consistent_window(*model, L);
  const double held = tr::conservation_loss(*model, clean).item<double>();
  EXPECT_LT(held, 1e-4);
  // A latent folded half-way along the window: the second half in another chart.
  torch::Tensor folded = clean.clone();
  folded.narrow(1, L / 2, L / 2).copy_(tr::rotation_about_z(torch::tensor({1.0f})).matmul(clean.narrow(1, L / 2, L / 2)));
  EXPECT_GT(tr::conservation_loss(*model, folded).item<double>(), 100.0 * held + 1e-2);
  // The same motion judged under another J.
  torch::manual_seed(8);
  auto other = tr::make_model(tr::ModelKind::kSo3, 1e-3, 1);
  EXPECT_GT(tr::conservation_loss(*other, clean).item<double>(), 100.0 * held);
  // A steady spin about a fixed inertial axis that is no principal axis
  // needs a torque: its body-frame momentum turns, its inertial one too.
  const torch::Tensor axis = torch::tensor({0.6f, -0.48f, 0.64f});
  std::vector<torch::Tensor> spin;
  for (std::int64_t t = 0; t < L; ++t) {
    spin.push_back(exp_rotation(axis * (100.0f * static_cast<float>(t) * 1e-3f)).matmul(clean[0][0]));
  }
  EXPECT_GT(tr::conservation_loss(*model, torch::stack(spin).unsqueeze(0)).item<double>(), 100.0 * held);
}

// ------------------------------------------------------------ fit

TEST(Fit, CostsAnEncoderErrorOfAFewDegreesAFewDegreesUnlikeTheTwoFrameRollout) {
  torch::manual_seed(3);
  auto model = tr::make_model(tr::ModelKind::kSo3, 1e-3, 1);
  const std::int64_t L = 10;
  const torch::Tensor clean = consistent_window(*model, L);
  EXPECT_LT(tr::fit_loss(*model, clean).item<double>(), 1e-3);
  // Every frame off by a random rotation of about 3 degrees.
  torch::manual_seed(21);
  const torch::Tensor noisy = clean.matmul(exp_rotation(0.05 * torch::randn({1, L, 3})));
  const double noise = (noisy - clean).pow(2).sum({-2, -1}).mean().item<double>();
  const double fit = tr::fit_loss(*model, noisy).item<double>();
  const torch::Tensor rolled = model->predict(noisy.select(1, 0), noisy.select(1, 1), L - 1).inertial_R_body;
  const double two_frame = (noisy.narrow(1, 1, L - 1) - rolled).pow(2).sum({-2, -1}).mean().item<double>();
  std::printf("noise %.4f, fit %.4f, two-frame rollout %.4f\n", noise, fit, two_frame);
  EXPECT_LT(fit, noise);  // converged: 6 of the window's 30 degrees of freedom fitted
  EXPECT_GT(two_frame, 3.0 * fit);
  // The gradient reaches J through the fitted trajectory.
  tr::fit_loss(*model, noisy).backward();
  double grad = 0.0;
  for (const auto& p : model->named_parameters()) {
    if (p.key().rfind("inertia.", 0) == 0 && p.value().grad().defined()) grad += p.value().grad().abs().sum().item<double>();
  }
  EXPECT_GT(grad, 0.0);
}

TEST(Fit, ARobustScaleKeepsTheTrajectoryOfTheOtherFramesWhenOneIsFarOff) {
  torch::manual_seed(3);
  auto model = tr::make_model(tr::ModelKind::kSo3, 1e-3, 1);
  const std::int64_t L = 10, far = 5;
  const torch::Tensor clean = consistent_window(*model, L);
  torch::Tensor R_ae = clean.clone();
  R_ae.select(1, far).copy_(tr::rotation_about_z(torch::tensor({2.5f})).matmul(clean.select(1, far)));
  // The gradient that reaches the frames that are right: least squares bends
  // the fitted trajectory towards the far frame, so they are pulled too.
  auto pull_on_the_others = [&](double scale) {
    const torch::Tensor R = R_ae.clone().requires_grad_(true);
    tr::fit_loss(*model, R, 1, scale).backward();
    const torch::Tensor g = R.grad().clone();
    g.select(1, far).zero_();
    return g.norm().item<double>();
  };
  const double least_squares = pull_on_the_others(0.0), robust = pull_on_the_others(0.5);
  std::printf("pull on the right frames: least squares %.4f, robust %.4f\n", least_squares, robust);
  EXPECT_LT(robust, 0.2 * least_squares);
  // Without a far frame the two agree to first order.
  const torch::Tensor noisy = clean.matmul(exp_rotation(0.02 * torch::randn({1, L, 3})));
  const double ls = tr::fit_loss(*model, noisy, 1, 0.0).item<double>(), rb = tr::fit_loss(*model, noisy, 1, 0.5).item<double>();
  EXPECT_NEAR(rb, ls, 0.05 * ls);
}

TEST(Fit, MoreStartsFindTheTrajectoryWhenTheFirstFramesAreWrong) {
  // Frames 8 dt apart (about 48 degrees), as the fit sees them at a stride.
  torch::manual_seed(3);
  auto model = tr::make_model(tr::ModelKind::kSo3, 1e-3, 1);
  const std::int64_t L = 9, S = 8;
  const torch::Tensor clean = consistent_window(*model, L, S);
  // Frames 0 .. 2 (those the first start trusts) in another chart.
  torch::Tensor R_ae = clean.clone();
  R_ae.narrow(1, 0, 3).copy_(tr::rotation_about_z(torch::tensor({2.5f})).matmul(clean.narrow(1, 0, 3)));
  const double c = 0.5;
  // What the true trajectory costs: the three far frames, the others nothing.
  const double far_cost = 3.0 * c * std::log1p(4.0 * (1.0 - std::cos(2.5)) / c) / static_cast<double>(L);
  auto fit_and_pull = [&](std::int64_t starts) {  // the cost, and the gradient on the right frames
    const torch::Tensor R = R_ae.clone().requires_grad_(true);
    const torch::Tensor cost = tr::fit_loss(*model, R, S, c, starts);
    cost.backward();
    return std::make_pair(cost.item<double>(), R.grad().narrow(1, 3, L - 3).norm().item<double>());
  };
  const auto [one, one_pull] = fit_and_pull(1);
  const auto [four, four_pull] = fit_and_pull(4);
  std::printf("robust fit cost: 1 start %.4f (pull %.4f), 4 starts %.4f (pull %.4f), true trajectory %.4f\n", one,
              one_pull, four, four_pull, far_cost);
  EXPECT_NEAR(four, far_cost, 0.05 * far_cost);  // the best start is the truth's
  EXPECT_GT(one, 1.2 * far_cost);
  EXPECT_LT(four_pull, 0.3 * one_pull);
  // On a clean window every start agrees with the first.
  EXPECT_LT(tr::fit_loss(*model, clean, S, 0.0, 4).item<double>(), 1e-3);
  EXPECT_THROW(tr::fit_loss(*model, clean, S, 0.0, 0), c10::Error);
}

TEST(Fit, PerUnitOfMotionALatentThatMovesLessDoesNotFitBetter) {
  torch::manual_seed(3);
  auto model = tr::make_model(tr::ModelKind::kSo3, 1e-3, 1);
  const std::int64_t L = 9, S = 8;
  // The same motion seen S dt apart, and at half the rate (S/2 dt apart: a
  // torque-free path too, Pi halved), each with the same encoder noise.
  torch::manual_seed(22);
  const torch::Tensor noise = exp_rotation(0.1 * torch::randn({1, L, 3}));
  const torch::Tensor fast = consistent_window(*model, L, S).matmul(noise);
  const torch::Tensor slow = consistent_window(*model, L, S / 2).matmul(noise);
  auto cost = [&](const torch::Tensor& R, bool per_motion) { return tr::fit_loss(*model, R, S, 0.0, 1, per_motion).item<double>(); };
  std::printf("fit cost: plain %.4f fast, %.4f slow; per unit of motion %.4f fast, %.4f slow\n", cost(fast, false),
              cost(slow, false), cost(fast, true), cost(slow, true));
  EXPECT_NEAR(cost(slow, false), cost(fast, false), 0.5 * cost(fast, false));  // the plain fit does not mind
  EXPECT_GT(cost(slow, true), 2.5 * cost(fast, true));                          // per unit of motion it does
  // A window at rest costs nothing, and its gradient is finite.
  const torch::Tensor rest = fast.narrow(1, 0, 1).expand({1, L, 3, 3}).clone().requires_grad_(true);
  const torch::Tensor at_rest = tr::fit_loss(*model, rest, S, 0.0, 1, true);
  at_rest.backward();
  EXPECT_LT(at_rest.item<double>(), 1e-6);
  EXPECT_TRUE(torch::isfinite(rest.grad()).all().item<bool>());
}

TEST(FitState, PredictsFromNNoisyFramesBetterThanFromTwoAndExactlyFromCleanOnes) {
  torch::manual_seed(3);
  auto model = tr::make_model(tr::ModelKind::kSo3, 1e-3, 1);
  const std::int64_t N = 12, H = 20;
  const torch::Tensor clean = consistent_window(*model, N + H);  // frames 0 .. N+H-1
  const torch::Tensor future = clean.narrow(1, N, H);
  auto error = [&](const torch::Tensor& R) { return (R - future).pow(2).sum({-2, -1}).mean().item<double>(); };
  // From clean frames: the state of frame 0 and the frames after the N seen.
  const tr::RigidBodyTensors s0 = tr::fit_state(*model, clean.narrow(1, 0, N));
  EXPECT_LT((tr::quat_to_matrix(s0.inertial_q_body) - clean.select(1, 0)).abs().max().item<double>(), 1e-4);
  EXPECT_LT(error(tr::predict_after_fit(*model, clean.narrow(1, 0, N), H)), 1e-6);
  // Every seen frame off by a random rotation of about 3 degrees.
  torch::manual_seed(23);
  const torch::Tensor noisy = clean.narrow(1, 0, N).matmul(exp_rotation(0.05 * torch::randn({1, N, 3})));
  const double fitted = error(tr::predict_after_fit(*model, noisy, H));
  const torch::Tensor two = model->predict(noisy.select(1, N - 2), noisy.select(1, N - 1), H).inertial_R_body;
  const double two_frame = error(two);
  std::printf("prediction error after %lld noisy frames: fitted %.4f, from the last two %.4f\n",
              static_cast<long long>(N), fitted, two_frame);
  EXPECT_LT(fitted, 0.2 * two_frame);
  EXPECT_THROW(tr::fit_state(*model, clean.narrow(1, 0, 2)), c10::Error);
  auto lstm = tr::make_model(tr::ModelKind::kLstm, 1e-3, 1);
  EXPECT_THROW(tr::fit_state(*lstm, clean.narrow(1, 0, N)), c10::Error);
}

TEST(AeHold, TrainsTheDecoderAndLeavesTheEncoderAlone) {
  torch::manual_seed(12);
  auto model = tr::make_model(tr::ModelKind::kSo3, 1e-3, 1);
  const torch::Tensor windows = torch::rand({2, 4, 3, 28, 28});
  auto grads = [&](bool hold) {
    model->zero_grad();
    tr::LossWeights w{1.0, 0.0, 0.0, 0.0};
    w.ae_decoder_only = hold;
    tr::compute_losses(*model, windows, w).total.backward();
    double encoder = 0.0, decoder = 0.0;
    for (const auto& p : model->named_parameters()) {
      if (!p.value().grad().defined()) continue;
      const double g = p.value().grad().abs().sum().item<double>();
      if (p.key().rfind("encoder.", 0) == 0) encoder += g;
      if (p.key().rfind("decoder.", 0) == 0) decoder += g;
    }
    return std::make_pair(encoder, decoder);
  };
  const auto [enc_free, dec_free] = grads(false);
  const auto [enc_held, dec_held] = grads(true);
  EXPECT_GT(enc_free, 0.0);
  EXPECT_EQ(enc_held, 0.0);
  EXPECT_GT(dec_held, 0.0);
  EXPECT_NEAR(dec_held, dec_free, 1e-6 * dec_free);  // the decoder's gradient is the same
  EXPECT_TRUE(tr::parse_schedule("ae=1,ae_hold=1", 9)[0].ae_decoder_only);
  EXPECT_FALSE(tr::parse_schedule("ae=1", 9)[0].ae_decoder_only);
  EXPECT_THROW(tr::parse_schedule("ae=1,ae_hold=2", 9), std::runtime_error);
}

TEST(FrameStride, IsEverySthFrameAtTheTimeStepSdt) {
  // A model at dt given every 3rd frame with stride 3 must compute what a
  // model at 3 dt (3 substeps: the same RK4 step) computes on those frames.
  const std::int64_t S = 3, L = 13;
  torch::manual_seed(5);
  auto strided = tr::make_model(tr::ModelKind::kSo3, 1e-3, 1);
  torch::manual_seed(5);
  auto coarse = tr::make_model(tr::ModelKind::kSo3, 3e-3, 3);
  torch::manual_seed(6);
  const torch::Tensor images = torch::rand({2, L, 3, 28, 28});
  tr::LossWeights w;
  w.fit = 1.0;
  w.conservation = 1.0;
  w.frame_stride = S;
  const tr::LossTerms a = tr::compute_losses(*strided, images, w);
  w.frame_stride = 1;
  const tr::LossTerms b = tr::compute_losses(*coarse, images.slice(1, 0, L, S), w);  // frames 0, 3, .., 12
  for (const auto& [name, x, y] : {std::tuple{"ae", a.ae, b.ae}, {"dyn", a.dyn, b.dyn}, {"latent_r", a.latent_r, b.latent_r},
                                   {"latent_pi", a.latent_pi, b.latent_pi}, {"fit", a.fit, b.fit},
                                   {"conservation", a.conservation, b.conservation}}) {
    EXPECT_NEAR(x.item<double>(), y.item<double>(), 1e-5 * std::abs(y.item<double>()) + 1e-9) << name;
  }
  // The lstm has no time step to stretch.
  const torch::Tensor R = consistent_window(*strided, 2);
  auto lstm = tr::make_model(tr::ModelKind::kLstm, 1e-3, 1);
  EXPECT_THROW(lstm->predict(R.select(1, 0), R.select(1, 1), 3, S), c10::Error);
  EXPECT_NO_THROW(lstm->predict(R.select(1, 0), R.select(1, 1), 3, 1));
}

// ------------------------------------------------------------ runs

class LearningRuns : public rbd_test::TrainerRunTest {
 protected:
  LearningRuns() : TrainerRunTest("rbd_trainer_learning_") {}

  // A diagnostic run on a tiny dataset of n trajectories, a curve point per batch.
  std::vector<nlohmann::json> ceiling_curve(const std::string& diagnostic, int n, int epochs) {
    rbd_test::TinyDataset spec;
    spec.n = n;
    const std::string data = root_ + "/data";
    rbd_test::write_tiny_dataset(data, spec);
    tr::TrainOptions o = options(data, root_ + "/run");
    o.epochs = epochs;
    o.batch = 16;
    o.seq_len = 4;
    o.lr = 3e-3;
    o.curve_minutes = 1e-9;
    o.diagnostic = diagnostic;
    tr::run_training(o);
    return curve_lines(o.out_dir);
  }

  std::vector<nlohmann::json> curve_lines(const std::string& run) {
    std::ifstream in(run + "/learning_curve.jsonl");
    std::vector<nlohmann::json> out;
    std::string line;
    while (std::getline(in, line)) {
      if (!line.empty()) out.push_back(nlohmann::json::parse(line));
    }
    return out;
  }
};

TEST_F(LearningRuns, WritesALearningCurveAndTrimsItOnResume) {
  rbd_test::TinyDataset spec;
  spec.n = 12;
  const std::string data = root_ + "/data";
  rbd_test::write_tiny_dataset(data, spec);
  tr::TrainOptions o = options(data, root_ + "/run");
  o.epochs = 2;
  o.batch = 8;
  o.seq_len = 5;
  o.curve_minutes = 1e-9;  // a point after every batch
  o.curve_horizon = 30;    // longer than the trajectories: clamped to 14
  tr::run_training(o);
  const auto lines = curve_lines(o.out_dir);
  const std::int64_t windows_per_epoch = 9 * (16 - 5 + 1);  // 9 training trajectories of 16 frames
  const std::int64_t batches_per_epoch = (windows_per_epoch + 7) / 8;
  ASSERT_EQ(static_cast<std::int64_t>(lines.size()), 1 + 2 * batches_per_epoch) << "the start, then one per batch";
  std::int64_t previous = -1;
  double previous_minutes = -1.0;
  for (const auto& j : lines) {
    for (const char* key : {"minutes", "windows_seen", "epoch", "stage", "att_enc_mean_deg", "att_enc_median_deg",
                            "att_enc_traj_mean_deg", "att_enc_traj_median_deg", "att_enc_sym_median_deg", "att_pred_mean_deg",
                            "att_pred_last_deg", "J_m0", "J_m1", "J_max_rel_err", "ae_mse_x1e3", "pred_mse_x1e3", "hold_mse_x1e3"}) {
      ASSERT_TRUE(j.contains(key)) << key << " in " << j.dump();
    }
    EXPECT_EQ(j.at("horizon").get<int>(), 14);
    EXPECT_GT(j.at("windows_seen").get<std::int64_t>(), previous);
    EXPECT_GE(j.at("minutes").get<double>(), previous_minutes);
    previous = j.at("windows_seen").get<std::int64_t>();
    previous_minutes = j.at("minutes").get<double>();
    const double a = j.at("att_enc_mean_deg").get<double>();
    EXPECT_TRUE(a >= 0.0 && a <= 180.0) << a;
    EXPECT_LE(j.at("att_enc_traj_mean_deg").get<double>(), a + 1e-9)
        << "an alignment fitted per trajectory can only fit better than one for all";
    EXPECT_LE(j.at("J_m0").get<double>(), j.at("J_m1").get<double>());
    EXPECT_FALSE(j.contains("att_pred_fit_mean_deg")) << "16 frames hold no 20 seen and 14 predicted";
  }
  EXPECT_EQ(lines.front().at("windows_seen").get<std::int64_t>(), 0);
  EXPECT_EQ(lines.back().at("windows_seen").get<std::int64_t>(), 2 * windows_per_epoch);

  // Points past the checkpoint are dropped on --resume: fake two extra points.
  {
    std::ofstream out(o.out_dir + "/learning_curve.jsonl", std::ios::app);
    out << R"({"minutes": 9, "windows_seen": 100000})" << "\n" << R"({"minutes": 9.5, "windows_)";
  }
  tr::TrainOptions more = o;
  more.resume = true;
  more.epochs = 3;
  tr::run_training(more);
  const auto resumed = curve_lines(o.out_dir);
  ASSERT_EQ(resumed.size(), lines.size() + static_cast<std::size_t>(batches_per_epoch));
  EXPECT_EQ(resumed.back().at("windows_seen").get<std::int64_t>(), 3 * windows_per_epoch);
  EXPECT_GT(resumed.back().at("minutes").get<double>(), lines.back().at("minutes").get<double>())
      << "the training time continues across --resume";
}

// Overwrites the stored states (quat, pi, omega) and the true J of a dataset with other,
// valid-looking values; the images stay.
void scramble_states(const std::string& dir) {
  for (const char* name : {"quat.npy", "pi.npy", "omega.npy"}) {
    const std::string path = dir + "/" + name;
    std::vector<std::int64_t> shape;
    std::vector<double> values;
    {
      const rbd::host::NpyFile f(path);
      shape = f.shape();
      values.assign(f.as_float64(), f.as_float64() + f.element_count());
    }
    std::mt19937_64 rng(7);
    std::normal_distribution<double> normal(0.0, 1.0);
    for (double& v : values) v = normal(rng);
    if (std::string(name) == "quat.npy") {
      for (std::size_t i = 0; i + 3 < values.size(); i += 4) {
        double s = 0.0;
        for (int k = 0; k < 4; ++k) s += values[i + static_cast<std::size_t>(k)] * values[i + static_cast<std::size_t>(k)];
        for (int k = 0; k < 4; ++k) values[i + static_cast<std::size_t>(k)] /= std::sqrt(s);
      }
    }
    rbd::host::write_npy(path, rbd::host::NpyDtype::kFloat64, shape, values.data(), values.size() * sizeof(double));
  }
  // The true inertia as well: another positive-definite J, off its axes.
  const std::string meta_path = dir + "/meta.json";
  nlohmann::json meta = nlohmann::json::parse(std::ifstream(meta_path));
  meta["J"] = {{2.5, 0.2, 0.0}, {0.2, 2.0, 0.1}, {0.0, 0.1, 1.5}};
  std::ofstream(meta_path) << meta.dump(2) << "\n";
}

// The last and the best checkpoint's tensors, by name ("last/..." and
// "best/..."): the best one is chosen by the validation L_dyn, so a truth
// that reached that choice would show here.
std::map<std::string, std::vector<float>> train_and_read(tr::TrainOptions o) {
  tr::run_training(o);
  std::map<std::string, std::vector<float>> out;
  for (const char* which : {"last", "best"}) {
    for (auto& [name, values] : tr::read_checkpoint_tensors(o.out_dir + "/checkpoint_" + which + ".pt")) {
      out[std::string(which) + "/" + name] = std::move(values);
    }
  }
  return out;
}

TEST_F(LearningRuns, LrDecoderGivesTheDecoderItsOwnRate) {
  rbd_test::TinyDataset spec;
  const std::string data = root_ + "/data";
  rbd_test::write_tiny_dataset(data, spec);
  auto run = [&](const std::string& name, const std::string& schedule) {
    tr::TrainOptions o = options(data, root_ + "/" + name);
    o.epochs = 1;
    o.batch = 8;
    o.seq_len = 4;
    o.schedule = schedule;
    return train_and_read(o);
  };
  // The same seed: the two runs start from the same weights.
  const auto start = run("start", "lr=1e-12,ae=1");
  const auto slow = run("slow", "lr=1e-6,ae=1");
  const auto fast = run("fast", "lr=1e-6,lr_decoder=1e-2,ae=1");
  auto moved = [&](const std::map<std::string, std::vector<float>>& m, const std::string& prefix) {
    double d = 0.0;
    for (const auto& [name, values] : m) {
      if (name.rfind("last/" + prefix, 0) != 0) continue;
      const auto& v0 = start.at(name);
      for (std::size_t i = 0; i < values.size(); ++i) d += std::abs(static_cast<double>(values[i]) - v0[i]);
    }
    return d;
  };
  const double enc_slow = moved(slow, "encoder."), enc_fast = moved(fast, "encoder.");
  const double dec_slow = moved(slow, "decoder."), dec_fast = moved(fast, "decoder.");
  std::printf("weights moved: encoder %.3g / %.3g, decoder %.3g / %.3g (lr 1e-6 / with lr_decoder 1e-2)\n", enc_slow,
              enc_fast, dec_slow, dec_fast);
  EXPECT_GT(dec_fast, 100.0 * dec_slow);
  EXPECT_LT(enc_fast, 10.0 * enc_slow) << "the encoder keeps the stage's rate";
  EXPECT_GT(enc_slow, 0.0);
  EXPECT_NEAR(tr::parse_schedule("ae=1,lr_decoder=3e-4", 9)[0].lr_decoder, 3e-4, 1e-15);
  EXPECT_THROW(tr::parse_schedule("ae=1,lr_decoder=0", 9), std::runtime_error);
}

// A decoder stage (ae_hold) moves the encoder through its BatchNorm running
// statistics unless the encoder runs in evaluation mode (experiments.md E63).
TEST_F(LearningRuns, EncoderEvalLeavesTheEncoderExactlyAsItWas) {
  rbd_test::TinyDataset spec;
  const std::string data = root_ + "/data";
  rbd_test::write_tiny_dataset(data, spec);
  auto run = [&](const std::string& name, const std::string& schedule, const std::string& init_from) {
    tr::TrainOptions o = options(data, root_ + "/" + name);
    o.epochs = 1;
    o.batch = 8;
    o.seq_len = 4;
    o.schedule = schedule;
    o.init_from = init_from;
    return train_and_read(o);
  };
  const auto start = run("start", "ae=1", "");
  const auto held = run("held", "ae=1,ae_hold=1,encoder_eval=1,lr_decoder=1e-3", root_ + "/start");
  const auto drifted = run("drifted", "ae=1,ae_hold=1,lr_decoder=1e-3", root_ + "/start");
  double held_encoder = 0.0, drifted_statistics = 0.0, drifted_weights = 0.0, held_decoder = 0.0;
  for (const auto& [name, v0] : start) {
    if (name.rfind("last/", 0) != 0) continue;
    const bool encoder = name.rfind("last/encoder.", 0) == 0, decoder = name.rfind("last/decoder.", 0) == 0;
    const bool statistic =  // BatchNorm's buffers
        name.find("running_") != std::string::npos || name.find("num_batches_tracked") != std::string::npos;
    for (std::size_t i = 0; i < v0.size(); ++i) {
      const double dh = std::abs(static_cast<double>(held.at(name)[i]) - v0[i]);
      const double dd = std::abs(static_cast<double>(drifted.at(name)[i]) - v0[i]);
      if (encoder) held_encoder += dh;
      if (encoder && statistic) drifted_statistics += dd;
      if (encoder && !statistic) drifted_weights += dd;
      if (decoder) held_decoder += dh;
    }
  }
  std::printf("encoder moved: held %.3g; drifted statistics %.3g, weights %.3g; decoder (held) %.3g\n", held_encoder,
              drifted_statistics, drifted_weights, held_decoder);
  EXPECT_EQ(held_encoder, 0.0) << "weights and BatchNorm statistics alike";
  EXPECT_GT(drifted_statistics, 0.0) << "without encoder_eval the statistics move";
  EXPECT_EQ(drifted_weights, 0.0) << "ae_hold: no gradient reaches the encoder's weights";
  EXPECT_GT(held_decoder, 0.0);
  // The same inside one run: after a stage that trained the encoder, Adam
  // holds moments for it and the weight decay is on. A zero gradient would
  // still move it (the moments, and the decay's normalised step of about lr);
  // no gradient at all does not. The first epoch is stage 0 exactly; one run
  // stops there, the other goes on through stage 1 in the same process.
  const std::int64_t windows_per_epoch = 7 * (10 - 4 + 1);  // 7 training trajectories of 10 frames
  auto staged = [&](const std::string& name, std::int64_t epochs) {
    tr::TrainOptions o = options(data, root_ + "/" + name);
    o.epochs = epochs;
    o.batch = 8;
    o.seq_len = 4;
    o.schedule = "until=" + std::to_string(windows_per_epoch) + ",ae=1; ae=1,ae_hold=1,encoder_eval=1,lr_decoder=1e-3";
    EXPECT_GT(o.weight_decay, 0.0);
    return train_and_read(o);
  };
  const auto after_stage0 = staged("stage0", 1), after_stage1 = staged("stage1", 2);
  double staged_encoder = 0.0, staged_decoder = 0.0;
  for (const auto& [name, v0] : after_stage0) {
    if (name.rfind("last/", 0) != 0) continue;
    for (std::size_t i = 0; i < v0.size(); ++i) {
      const double d = std::abs(static_cast<double>(after_stage1.at(name)[i]) - v0[i]);
      if (name.rfind("last/encoder.", 0) == 0) staged_encoder += d;
      if (name.rfind("last/decoder.", 0) == 0) staged_decoder += d;
    }
  }
  std::printf("after a stage that trained it: encoder moved %.3g, decoder %.3g\n", staged_encoder, staged_decoder);
  EXPECT_EQ(staged_encoder, 0.0) << "Adam must skip the parameters that no term reaches";
  EXPECT_GT(staged_decoder, 0.0);
  EXPECT_TRUE(tr::parse_schedule("ae=1,encoder_eval=1", 9)[0].encoder_eval);
  EXPECT_FALSE(tr::parse_schedule("ae=1", 9)[0].encoder_eval);
  EXPECT_THROW(tr::parse_schedule("ae=1,encoder_eval=2", 9), std::runtime_error);
}

TEST_F(LearningRuns, TheCurveScoresThePredictionAfterAFitWhenTheTrajectoriesAreLongEnough) {
  rbd_test::TinyDataset spec;
  spec.n = 10;
  spec.steps = 34;  // 35 frames: 20 seen + a horizon of 15
  const std::string data = root_ + "/data";
  rbd_test::write_tiny_dataset(data, spec);
  tr::TrainOptions o = options(data, root_ + "/run");
  o.epochs = 1;
  o.batch = 16;
  o.seq_len = 4;
  o.curve_horizon = 15;
  tr::run_training(o);
  const auto lines = curve_lines(o.out_dir);
  ASSERT_GE(lines.size(), 1u);
  const nlohmann::json& j = lines.front();
  for (const char* key : {"att_pred_fit_mean_deg", "att_pred_fit_last_deg", "pred_fit_mse_x1e3", "hold_fit_mse_x1e3"}) {
    ASSERT_TRUE(j.contains(key)) << key << " in " << j.dump();
    EXPECT_TRUE(std::isfinite(j.at(key).get<double>())) << key;
  }
  EXPECT_EQ(j.at("fit_observed_frames").get<int>(), tr::kFitObservedFrames);
  EXPECT_EQ(j.at("horizon").get<int>(), 15);
  const double a = j.at("att_pred_fit_mean_deg").get<double>();
  EXPECT_TRUE(a >= 0.0 && a <= 180.0) << a;
  EXPECT_GT(j.at("hold_fit_mse_x1e3").get<double>(), 0.0);
  EXPECT_NE(j.at("hold_fit_mse_x1e3").get<double>(), j.at("hold_mse_x1e3").get<double>()) << "frame 19 held, not frame 1";
}

TEST_F(LearningRuns, NoGroundTruthReachesTrainingButTheDiagnosticUsesIt) {
  rbd_test::TinyDataset spec;
  spec.n = 10;
  spec.steps = 9;
  const std::string data = root_ + "/data", scrambled = root_ + "/scrambled";
  rbd_test::write_tiny_dataset(data, spec);
  rbd_test::write_tiny_dataset(scrambled, spec);
  scramble_states(scrambled);
  auto base = [&](const std::string& d, const std::string& run) {
    tr::TrainOptions o = options(d, root_ + "/" + run);
    o.epochs = 3;  // three best-checkpoint decisions
    o.batch = 8;
    o.seq_len = 5;
    o.curve_minutes = 1e-9;  // the curve reads the truth after every batch
    return o;
  };
  // A chart (rbd-chart's output would come from the images, which the two
  // datasets share; here any fixed unit quaternions): the same file for both.
  const std::string chart = root_ + "/chart.npy";
  {
    std::vector<double> q(static_cast<std::size_t>(spec.n * (spec.steps + 1) * 4), 0.0);
    for (std::size_t i = 0; i < q.size(); i += 4) {
      const double a = 0.1 * static_cast<double>(i / 4);
      q[i] = std::cos(a);
      q[i + 2] = std::sin(a);
    }
    rbd::host::write_npy(chart, rbd::host::NpyDtype::kFloat64, {spec.n, spec.steps + 1, 4}, q.data(),
                         q.size() * sizeof(double));
  }
  // The paper's losses with the spread prior, a curriculum with J's own rate,
  // one with every self-supervised term and stage field, and the chart recipe
  // (the decoder beside the chart and the fit at its own rate, then a decoder
  // stage with the encoder in evaluation mode).
  for (int variant = 0; variant < 4; ++variant) {
    tr::TrainOptions a = base(data, "a" + std::to_string(variant)), b = base(scrambled, "b" + std::to_string(variant));
    if (variant == 0) {
      a.w_spread = b.w_spread = 0.5;
    } else if (variant == 1) {
      a.schedule = b.schedule = "until=16,seq=3,ae=1,latent_r=0.1,spread=1; ae=1,dyn=1,latent_r=1,latent_pi=1";
      a.lr_inertia = b.lr_inertia = 3e-3;
    } else if (variant == 2) {
      a.schedule = b.schedule =
          "until=16,roll=3,lr=2e-3,latent_r=1,latent_pi=1,consensus=1,conservation=1,fit=1,fit_starts=3,fit_norm=1,"
          "fit_scale=0.5,rotate=1,spread=1; "
          "stride=2,ae=1,dyn=1,latent_r=1";
    } else {
      a.chart = b.chart = chart;
      a.schedule = b.schedule =
          "until=16,stride=2,chart=1,ae=1,ae_hold=1,lr_decoder=1e-3; "
          "until=32,fit=1,fit_starts=2,fit_norm=1,spread=1,ae=1,ae_hold=1,lr_decoder=1e-3; "
          "seq=3,ae=1,ae_hold=1,encoder_eval=1,lr_decoder=1e-3";
    }
    const auto ma = train_and_read(a), mb = train_and_read(b);
    ASSERT_EQ(ma.size(), mb.size());
    for (const auto& [name, values] : ma) EXPECT_EQ(values, mb.at(name)) << "variant " << variant << ": " << name;
    // The curves do see the truth: they differ.
    std::ifstream ca(a.out_dir + "/learning_curve.jsonl"), cb(b.out_dir + "/learning_curve.jsonl");
    std::string la, lb;
    std::getline(ca, la);
    std::getline(cb, lb);
    EXPECT_NE(nlohmann::json::parse(la).at("att_enc_mean_deg"), nlohmann::json::parse(lb).at("att_enc_mean_deg"));
  }
  // Runs that do use the truth (the attitudes, or J) give other models: the
  // comparison above can see a leak of either.
  for (const char* diagnostic : {"true-inertia", "supervised-encoder"}) {
    tr::TrainOptions ta = base(data, std::string("diag-a-") + diagnostic), tb = base(scrambled, std::string("diag-b-") + diagnostic);
    ta.diagnostic = tb.diagnostic = diagnostic;
    const auto ma = train_and_read(ta), mb = train_and_read(tb);
    bool differs = false;
    for (const auto& [name, values] : ma) differs = differs || values != mb.at(name);
    EXPECT_TRUE(differs) << diagnostic;
  }
  tr::TrainOptions da = base(data, "diag-a-supervised-encoder");
  da.diagnostic = "supervised-encoder";
  std::ifstream cfg(da.out_dir + "/config.json");
  EXPECT_EQ(nlohmann::json::parse(cfg).at("diagnostic"), "supervised-encoder");
  // rbd-export refuses it: a ceiling is not a model.
  const std::string log = root_ + "/export.log";
  const std::string command = std::string(RBD_EXPORT_EXE) + " --run " + da.out_dir + " --out " + root_ + "/model > " +
                              log + " 2>&1";
  EXPECT_NE(std::system(command.c_str()), 0);
  std::ifstream in(log);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("diagnostic run"), std::string::npos) << text;
  EXPECT_FALSE(fs::exists(root_ + "/model.int8.rbdm"));
}

TEST_F(LearningRuns, SupervisedEncoderCeilingLearnsTheAttitude) {
  // The ceiling learns what the self-supervised runs must find: on the tiny
  // dataset the curve's aligned attitude error falls well below a random
  // latent's.
  const auto lines = ceiling_curve("supervised-encoder", 24, 15);
  ASSERT_GE(lines.size(), 2u);
  const double first = lines.front().at("att_enc_median_deg").get<double>();
  const double last = lines.back().at("att_enc_median_deg").get<double>();
  std::printf("supervised encoder: aligned median attitude error %.1f -> %.1f deg\n", first, last);
  EXPECT_LT(last, 25.0);
  EXPECT_LT(last, 0.5 * first);

  // A run started from it begins where it ended, and is marked diagnostic:
  // its weights saw the truth.
  tr::TrainOptions o = options(root_ + "/data", root_ + "/from-ceiling");
  o.epochs = 1;
  o.batch = 16;
  o.seq_len = 4;
  o.curve_minutes = 1e-9;
  o.init_from = root_ + "/run";
  tr::run_training(o);
  const auto started = curve_lines(o.out_dir);
  ASSERT_GE(started.size(), 2u);
  EXPECT_EQ(started.front().at("windows_seen").get<std::int64_t>(), 0);
  EXPECT_NEAR(started.front().at("att_enc_median_deg").get<double>(), last, 1e-9);
  std::ifstream in(o.out_dir + "/config.json");
  const nlohmann::json config = nlohmann::json::parse(in);
  EXPECT_EQ(config.at("diagnostic"), "supervised-encoder (inherited through --init-from)");
  EXPECT_EQ(config.at("init_from").at("run"), fs::absolute(root_ + "/run").lexically_normal().string());
}

TEST_F(LearningRuns, InitInertiaFromAModelFileStartsJThereAndLearnsOn) {
  rbd_test::TinyDataset spec;
  const std::string data = root_ + "/data";
  rbd_test::write_tiny_dataset(data, spec);
  auto short_run = [&](const std::string& name, std::uint64_t seed) {
    tr::TrainOptions o = options(data, root_ + "/" + name);
    o.epochs = 1;
    o.batch = 8;
    o.seq_len = 4;
    o.seed = seed;
    o.lr_inertia = 1e-2;
    o.curve_minutes = 1e-9;  // a point per batch: the first is the initial J
    return o;
  };
  // A model file whose J is the source run's last.
  tr::TrainOptions source = short_run("source", 3);
  tr::run_training(source);
  const auto source_curve = curve_lines(source.out_dir);
  ASSERT_GE(source_curve.size(), 2u);
  const std::string model = root_ + "/source-model";
  const std::string command = std::string(RBD_EXPORT_EXE) + " --run " + source.out_dir + " --out " + model +
                              " --range-search none > " + root_ + "/source-export.log 2>&1";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;

  tr::TrainOptions plain = short_run("plain", 5), started = short_run("started", 5);
  started.init_inertia_from = model + ".f32.rbdm";
  tr::run_training(plain);
  tr::run_training(started);
  const auto plain_curve = curve_lines(plain.out_dir), started_curve = curve_lines(started.out_dir);
  ASSERT_GE(started_curve.size(), 2u);
  for (const char* m : {"J_m0", "J_m1"}) {
    const double from_file = source_curve.back().at(m).get<double>();
    EXPECT_NEAR(started_curve.front().at(m).get<double>(), from_file, 1e-5) << m << ": J starts at the file's";
    EXPECT_GT(std::abs(plain_curve.front().at(m).get<double>() - from_file), 1e-3)
        << m << ": the seed's random J is elsewhere, so the test can see the option";
  }
  EXPECT_NE(started_curve.back().at("J_m0").get<double>(), started_curve.front().at("J_m0").get<double>())
      << "J goes on learning";
  EXPECT_NE(started_curve.front().at("att_enc_mean_deg"), source_curve.back().at("att_enc_mean_deg"))
      << "only J is taken from the file, not the networks";
  const nlohmann::json config = nlohmann::json::parse(std::ifstream(started.out_dir + "/config.json"));
  const nlohmann::json& record = config.at("init_inertia_from");
  EXPECT_EQ(record.at("fnv1a64").get<std::string>().size(), 16u);
  const auto& J = record.at("J");
  EXPECT_NEAR(J[0][0].get<double>() + J[1][1].get<double>() + J[2][2].get<double>(), 1.0, 1e-9);
  EXPECT_NEAR(J[0][1].get<double>(), J[1][0].get<double>(), 1e-7);
  EXPECT_TRUE(nlohmann::json::parse(std::ifstream(plain.out_dir + "/config.json")).at("init_inertia_from").is_null());

  // Refused: another model kind, the true-inertia diagnostic, a file that is not a model, and a
  // resumed run whose J source changed.
  auto expect_refused = [&](auto change, const char* what) {
    tr::TrainOptions bad = short_run(std::string("bad-") + what, 5);
    bad.init_inertia_from = model + ".f32.rbdm";
    change(bad);
    EXPECT_THROW(tr::run_training(bad), std::runtime_error) << what;
  };
  expect_refused([](tr::TrainOptions& b) { b.model = "lstm"; b.lr_inertia = 0.0; }, "lstm");
  expect_refused([](tr::TrainOptions& b) { b.diagnostic = "true-inertia"; }, "true-inertia");
  expect_refused([&](tr::TrainOptions& b) { b.init_inertia_from = source.out_dir + "/config.json"; }, "not-a-model");
  tr::TrainOptions again = started;
  again.resume = true;
  again.epochs = 2;
  again.init_inertia_from = model + ".int8.rbdm";
  EXPECT_THROW(tr::run_training(again), std::runtime_error) << "a resumed run with another J source";
}

TEST_F(LearningRuns, TrueInertiaDiagnosticHoldsTheTrueJAndTrainsTheRest) {
  const auto lines = ceiling_curve("true-inertia", 16, 2);
  ASSERT_GE(lines.size(), 2u);
  for (const auto& line : lines) EXPECT_LT(line.at("J_max_rel_err").get<double>(), 1e-6);
  EXPECT_NE(lines.back().at("att_enc_median_deg").get<double>(), lines.front().at("att_enc_median_deg").get<double>());
  EXPECT_NE(lines.back().at("ae_mse_x1e3").get<double>(), lines.front().at("ae_mse_x1e3").get<double>());
}

TEST_F(LearningRuns, SupervisedDecoderCeilingReconstructsFromTheTruth) {
  const auto lines = ceiling_curve("supervised-decoder", 16, 6);
  ASSERT_GE(lines.size(), 2u);
  ASSERT_TRUE(lines.front().contains("decoder_ceiling_mse_x1e3"));
  const double first = lines.front().at("decoder_ceiling_mse_x1e3").get<double>();
  const double last = lines.back().at("decoder_ceiling_mse_x1e3").get<double>();
  std::printf("supervised decoder: pixel MSE x1e3 from the true attitude %.2f -> %.2f\n", first, last);
  EXPECT_LT(last, 0.75 * first);
  EXPECT_NEAR(lines.back().at("att_enc_median_deg").get<double>(), lines.front().at("att_enc_median_deg").get<double>(),
              1e-9)
      << "the decoder ceiling trains the decoder alone";
}

TEST_F(LearningRuns, AChartRunPullsTheEncoderToTheChartAndRefusesABadChart) {
  rbd_test::TinyDataset spec;
  const std::string data = root_ + "/data";
  rbd_test::write_tiny_dataset(data, spec);
  const std::int64_t n = spec.n, frames = spec.steps + 1;
  // A chart: every frame at the attitude of a half turn about x (any unit quaternions would do).
  std::vector<double> q(static_cast<std::size_t>(n * frames * 4), 0.0);
  for (std::size_t i = 0; i < q.size(); i += 4) q[i + 1] = 1.0;
  auto write_chart = [&](const std::string& path, const std::vector<double>& values, std::int64_t trajectories) {
    rbd::host::write_npy(path, rbd::host::NpyDtype::kFloat64, {trajectories, frames, 4}, values.data(),
                         values.size() * sizeof(double));
  };
  const std::string chart = root_ + "/chart.npy";
  write_chart(chart, q, n);
  tr::TrainOptions o = options(data, root_ + "/run");
  o.epochs = 3;
  o.batch = 8;
  o.seq_len = 4;
  o.chart = chart;
  o.schedule = "chart=1";
  tr::run_training(o);
  std::ifstream metrics(o.out_dir + "/metrics.jsonl");
  std::vector<double> chart_loss;
  for (std::string line; std::getline(metrics, line);) chart_loss.push_back(nlohmann::json::parse(line).at("train").at("chart"));
  ASSERT_EQ(chart_loss.size(), 3u);
  EXPECT_GT(chart_loss.front(), 0.0);
  EXPECT_LT(chart_loss.back(), chart_loss.front()) << "training on the chart term alone must lower it";
  const nlohmann::json config = nlohmann::json::parse(std::ifstream(o.out_dir + "/config.json"));
  EXPECT_EQ(config.at("chart").at("fnv1a64").get<std::string>().size(), 16u);

  auto expect_refused = [&](auto change, const char* what) {
    tr::TrainOptions bad = options(data, root_ + "/run-" + std::string(what));
    bad.epochs = 1;
    bad.batch = 8;
    bad.seq_len = 4;
    bad.chart = chart;
    bad.schedule = "chart=1";
    change(bad);
    EXPECT_THROW(tr::run_training(bad), std::runtime_error) << what;
  };
  expect_refused([](tr::TrainOptions& b) { b.chart.clear(); }, "chart weight without a chart");
  expect_refused([](tr::TrainOptions& b) { b.schedule = "ae=1"; }, "a chart no stage weights");
  const std::string short_chart = root_ + "/short.npy";
  write_chart(short_chart, std::vector<double>(q.begin(), q.end() - frames * 4), n - 1);
  expect_refused([&](tr::TrainOptions& b) { b.chart = short_chart; }, "a chart of another dataset");
  std::vector<double> not_unit = q;
  not_unit[5] = 0.5;
  const std::string bad_chart = root_ + "/not-unit.npy";
  write_chart(bad_chart, not_unit, n);
  expect_refused([&](tr::TrainOptions& b) { b.chart = bad_chart; }, "not unit quaternions");
  // A resumed run refuses a chart that changed (here: half turns about y instead).
  std::vector<double> other(q.size(), 0.0);
  for (std::size_t i = 0; i < other.size(); i += 4) other[i + 2] = 1.0;
  write_chart(chart, other, n);
  tr::TrainOptions again = o;
  again.resume = true;
  again.epochs = 4;
  try {
    tr::run_training(again);
    ADD_FAILURE() << "a resumed run took a changed chart";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("chart"), std::string::npos) << e.what();
  }
}

TEST_F(LearningRuns, RefusesBadLearningOptions) {
  rbd_test::TinyDataset spec;
  const std::string data = root_ + "/data";
  rbd_test::write_tiny_dataset(data, spec);
  auto expect_refused = [&](auto change, const char* what) {
    tr::TrainOptions o = options(data, root_ + "/run-" + std::string(what));
    o.epochs = 1;
    o.batch = 8;
    o.seq_len = 4;
    change(o);
    EXPECT_THROW(tr::run_training(o), std::runtime_error) << what;
  };
  expect_refused([](tr::TrainOptions& o) { o.diagnostic = "labels"; }, "unknown diagnostic");
  expect_refused([](tr::TrainOptions& o) { o.diagnostic = "supervised-encoder"; o.model = "hgn"; }, "diagnostic hgn");
  expect_refused([](tr::TrainOptions& o) { o.schedule = "ae=1"; o.w_spread = 1.0; }, "schedule and weights");
  expect_refused([](tr::TrainOptions& o) { o.schedule = "until=5,ae=1;latent_r=1"; o.model = "lstm"; }, "latent lstm");
  expect_refused([](tr::TrainOptions& o) { o.lr_inertia = 1e-3; o.model = "node"; }, "lr-inertia node");
  expect_refused([](tr::TrainOptions& o) { o.curve_minutes = -1.0; }, "negative curve minutes");
  expect_refused([](tr::TrainOptions& o) { o.model = "hgn"; o.w_rotate = 1.0; }, "rotate hgn");
  expect_refused([](tr::TrainOptions& o) { o.diagnostic = "true-inertia"; o.model = "lstm"; }, "true-inertia lstm");
  expect_refused([](tr::TrainOptions& o) { o.model = "node"; o.w_conservation = 1.0; }, "conservation node");
  expect_refused([](tr::TrainOptions& o) { o.schedule = "consensus=1"; o.model = "lstm"; }, "consensus lstm");
  expect_refused([](tr::TrainOptions& o) { o.model = "node"; o.w_fit = 1.0; }, "fit node");
  expect_refused([](tr::TrainOptions& o) { o.schedule = "stride=2,ae=1"; o.model = "lstm"; }, "stride lstm");
  expect_refused([&](tr::TrainOptions& o) { o.init_from = root_ + "/no-such-run"; }, "init-from missing");
  tr::TrainOptions lstm = options(data, root_ + "/lstm-source");
  lstm.epochs = 1;
  lstm.batch = 8;
  lstm.seq_len = 4;
  lstm.model = "lstm";
  tr::run_training(lstm);
  expect_refused([&](tr::TrainOptions& o) { o.init_from = lstm.out_dir; }, "init-from another model");
}

}  // namespace
