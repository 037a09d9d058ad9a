// The trainer's differentiable SO(3) and dynamics code (LibTorch) against
// the flight runtime's float code on the same inputs, and the finiteness of
// its gradients at the log map's singular ends.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <random>

#include "models.h"
#include "rbd/dynamics.h"
#include "rbd/limits.h"
#include "rbd/so3.h"
#include "so3_torch.h"
#include "test_support.h"

namespace {
using torch::Tensor;
namespace tr = rbd::trainer;

Tensor to_tensor(const rbd::Mat3& R) {
  Tensor t = torch::empty({3, 3});
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) t[r][c] = R.m[r][c];
  return t;
}

Tensor to_tensor(const rbd::Quat& q) { return torch::tensor({q.w, q.x, q.y, q.z}); }

float max_abs_diff(const Tensor& a, const Tensor& b) { return (a - b).abs().max().item<float>(); }

rbd::Mat3 random_rotation(std::mt19937_64& rng) { return rbd_test::to_float(rbd_test::random_quaternion(rng).toRotationMatrix()); }

// exp(theta hat(n)) in double, rounded to float.
rbd::Mat3 rotation_about(const Eigen::Vector3d& axis, double theta) {
  return rbd_test::to_float(Eigen::AngleAxisd(theta, axis.normalized()).toRotationMatrix());
}

bool all_finite(const Tensor& t) { return torch::isfinite(t).all().item<bool>(); }

TEST(TrainerSo3, S2S2MatchesRuntime) {
  std::mt19937_64 rng(11);
  std::normal_distribution<float> n(0.0f, 1.0f);
  float worst = 0.0f;
  int compared = 0;
  for (int i = 0; i < 2000; ++i) {
    float z[6];
    for (float& v : z) v = n(rng);
    rbd::Mat3 R{};
    if (rbd::s2s2_to_rotation(z, &R) != rbd::Status::kOk) continue;
    const Tensor Rt = tr::s2s2_to_rotation(torch::from_blob(z, {6}).clone());
    worst = std::max(worst, max_abs_diff(Rt, to_tensor(R)));
    ++compared;
  }
  EXPECT_GT(compared, 1990);
  EXPECT_LT(worst, 1e-5f);
  // The decoder input is the first two columns.
  const Tensor z = torch::randn({5, 6});
  const Tensor R = tr::s2s2_to_rotation(z);
  EXPECT_LT(max_abs_diff(tr::s2s2_to_rotation(tr::rotation_to_s2s2(R)), R), 1e-6f);
}

TEST(TrainerSo3, LogMapAndAngularVelocityMatchRuntime) {
  std::mt19937_64 rng(12);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<rbd::Mat3> cases;
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3d axis = rbd_test::random_quaternion(rng).vec().normalized();
    cases.push_back(rotation_about(axis, M_PI * u(rng)));                  // theta in [0, pi)
  }
  const Eigen::Vector3d axis(0.3, -0.5, 0.8);
  for (double theta : {0.0, 1e-9, 1e-6, 1e-4, 1e-2, M_PI / 2 - 1e-3, M_PI / 2 + 1e-3, M_PI - 1e-2, M_PI - 1e-4,
                       M_PI - 1e-6, M_PI}) {
    cases.push_back(rotation_about(axis, theta));
  }
  cases.push_back(rbd::identity());
  float worst = 0.0f;
  for (const rbd::Mat3& R : cases) {
    rbd::Vec3 phi{};
    ASSERT_EQ(rbd::so3_log(R, &phi), rbd::Status::kOk);
    const Tensor phi_t = tr::so3_log(to_tensor(R));
    const Tensor phi_rt = torch::tensor({phi.x, phi.y, phi.z});
    // At theta = pi exactly, n and -n are the same rotation.
    const float d = std::min(max_abs_diff(phi_t, phi_rt), rbd::norm(phi) > 3.14f ? max_abs_diff(phi_t, -phi_rt) : 1e9f);
    worst = std::max(worst, d);
  }
  EXPECT_LT(worst, 1e-5f);

  // Omega from two frames (batched), dt = 1e-3.
  std::vector<Tensor> R0s, R1s, expected;
  for (int i = 0; i < 200; ++i) {
    const rbd::Mat3 R0 = random_rotation(rng);
    const rbd::Mat3 R1 = rbd::matmul(R0, rotation_about(rbd_test::random_quaternion(rng).vec(), 0.3 * u(rng)));
    rbd::Vec3 w{};
    ASSERT_EQ(rbd::body_angular_velocity(R0, R1, 1e-3f, &w), rbd::Status::kOk);
    R0s.push_back(to_tensor(R0));
    R1s.push_back(to_tensor(R1));
    expected.push_back(torch::tensor({w.x, w.y, w.z}));
  }
  const Tensor w_t = tr::body_angular_velocity(torch::stack(R0s), torch::stack(R1s), 1e-3);
  // rad/s at dt = 1e-3: compare the rotation per step, omega * dt, to 1e-5.
  EXPECT_LT(max_abs_diff(w_t * 1e-3, torch::stack(expected) * 1e-3), 1e-5f);
}

TEST(TrainerSo3, QuaternionConversionsMatchRuntime) {
  std::mt19937_64 rng(13);
  float worst_R = 0.0f, worst_q = 0.0f;
  std::vector<Tensor> qs, Rs, qrt;
  for (int i = 0; i < 2000; ++i) {
    const rbd::Quat q = rbd_test::to_float(rbd_test::random_quaternion(rng));
    const rbd::Mat3 R = rbd::quat_to_matrix(q);
    rbd::Quat back{};
    ASSERT_EQ(rbd::shepperd_quaternion(R, &back), rbd::Status::kOk);
    qs.push_back(to_tensor(q));
    Rs.push_back(to_tensor(R));
    qrt.push_back(to_tensor(back));
  }
  worst_R = max_abs_diff(tr::quat_to_matrix(torch::stack(qs)), torch::stack(Rs));
  worst_q = max_abs_diff(tr::shepperd_quaternion(torch::stack(Rs)), torch::stack(qrt));
  EXPECT_LT(worst_R, 1e-5f);
  EXPECT_LT(worst_q, 1e-5f);
  // Every Shepperd branch is exercised: rotations by pi about each axis and identity.
  for (const Eigen::Vector3d& a : {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, 0, 1)}) {
    const rbd::Mat3 R = rotation_about(a, M_PI - 1e-3);
    rbd::Quat q{};
    ASSERT_EQ(rbd::shepperd_quaternion(R, &q), rbd::Status::kOk);
    EXPECT_LT(max_abs_diff(tr::shepperd_quaternion(to_tensor(R)), to_tensor(q)), 1e-5f);
  }
}

TEST(TrainerSo3, Rk4RolloutMatchesRuntime) {
  // A general (non-diagonal) J, |Pi| = 5, 100 steps of 0.01 s with 2 sub-steps.
  const rbd::Mat3 J{{{1.0f, 0.1f, -0.05f}, {0.1f, 2.0f, 0.2f}, {-0.05f, 0.2f, 3.0f}}};
  rbd::Inertia inertia{};
  ASSERT_EQ(rbd::make_inertia(J, &inertia), rbd::Status::kOk);
  std::mt19937_64 rng(14);
  const int B = 8, steps = 100;
  std::vector<Tensor> q0s, p0s, q_rt, p_rt;
  for (int b = 0; b < B; ++b) {
    rbd::RigidBodyState s{rbd_test::to_float(rbd_test::random_quaternion(rng)), {3.0f, -2.0f + 0.5f * b, 3.0f}};
    q0s.push_back(to_tensor(s.inertial_q_body));
    p0s.push_back(torch::tensor({s.pi_body.x, s.pi_body.y, s.pi_body.z}));
    std::vector<rbd::RigidBodyState> out(steps);
    ASSERT_EQ(rbd::rollout(s, inertia, {0.01f, 2}, steps, out.data(), steps), rbd::Status::kOk);
    std::vector<Tensor> qs, ps;
    for (const auto& o : out) {
      qs.push_back(to_tensor(o.inertial_q_body));
      ps.push_back(torch::tensor({o.pi_body.x, o.pi_body.y, o.pi_body.z}));
    }
    q_rt.push_back(torch::stack(qs));
    p_rt.push_back(torch::stack(ps));
  }
  const Tensor J_inv = to_tensor(inertia.J_inv);
  const tr::RigidBodyTensors out = tr::rollout({torch::stack(q0s), torch::stack(p0s)}, J_inv, 0.01, 2, steps);
  ASSERT_EQ(out.inertial_q_body.sizes(), (std::vector<int64_t>{B, steps, 4}));
  EXPECT_LT(max_abs_diff(out.inertial_q_body, torch::stack(q_rt)), 1e-5f);
  const Tensor p_ref = torch::stack(p_rt);
  EXPECT_LT(max_abs_diff(out.pi_body, p_ref) / p_ref.norm(2, -1).max().item<float>(), 1e-5f);
  // The kinematics have the factor 1/2: the attitude really moves.
  EXPECT_GT(max_abs_diff(out.inertial_q_body.select(1, steps - 1), torch::stack(q0s)), 0.1f);
}

TEST(TrainerSo3, StepRotationBoundAgreesWithTheRuntime) {
  // rbd-eval leaves out the trajectories whose state the runtime refuses
  // (kRateOutOfRange); within_step_rotation must decide as check_step_rotation
  // does, on both sides of the bound, for general J at several scales.
  std::mt19937_64 rng(31);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  int within = 0, beyond = 0;
  for (int trial = 0; trial < 400; ++trial) {
    const float scale = std::pow(10.0f, 2.0f * u(rng));  // J's scale 0.01 .. 100
    const rbd::Mat3 J{{{scale * (1.0f + 0.2f * u(rng)), 0.05f * scale * u(rng), 0.0f},
                       {0.0f, scale * (2.0f + 0.2f * u(rng)), 0.1f * scale * u(rng)},
                       {0.0f, 0.0f, scale * (3.0f + 0.2f * u(rng))}}};
    rbd::Mat3 Js = J;  // symmetric: the upper triangle mirrored
    Js.m[1][0] = J.m[0][1];
    Js.m[2][1] = J.m[1][2];
    rbd::Inertia inertia{};
    ASSERT_EQ(rbd::make_inertia(Js, &inertia), rbd::Status::kOk);
    const float h = 0.01f * (1.5f + u(rng));
    const float magnitude = scale * std::pow(10.0f, 3.0f * u(rng));
    const rbd::Vec3 pi{magnitude * u(rng), magnitude * u(rng), magnitude * u(rng)};
    double frobenius_sq = 0.0, twice_energy = 0.0;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        frobenius_sq += double(inertia.J_inv.m[r][c]) * inertia.J_inv.m[r][c];
        const double pr = r == 0 ? pi.x : r == 1 ? pi.y : pi.z, pc = c == 0 ? pi.x : c == 1 ? pi.y : pi.z;
        twice_energy += pr * inertia.J_inv.m[r][c] * pc;
      }
    const double bound = h * std::sqrt(twice_energy * std::sqrt(frobenius_sq));
    if (std::abs(bound / rbd::kMaxStepRotation - 1.0) < 1e-4) continue;  // float and double may part here
    const rbd::Status runtime = rbd::check_step_rotation(pi, inertia.J_inv, h);
    const bool ours = tr::within_step_rotation(torch::tensor({pi.x, pi.y, pi.z}, torch::kFloat64),
                                               to_tensor(inertia.J_inv).to(torch::kFloat64), h,
                                               static_cast<double>(rbd::kMaxStepRotation))
                          .item<bool>();
    EXPECT_EQ(ours, runtime == rbd::Status::kOk) << "trial " << trial;
    (ours ? within : beyond) += 1;
  }
  EXPECT_GT(within, 30) << "both sides of the bound are tried";
  EXPECT_GT(beyond, 30);
  const Tensor nan_pi = torch::full({3}, std::nan(""), torch::kFloat64);
  EXPECT_FALSE(tr::within_step_rotation(nan_pi, torch::eye(3, torch::kFloat64), 0.01, 1.5).item<bool>());
}

Tensor grad_of(const Tensor& input, const std::function<Tensor(const Tensor&)>& f) {
  Tensor x = input.clone().set_requires_grad(true);
  f(x).backward();
  return x.grad();
}

TEST(TrainerSo3, LogMapGradientsFiniteAtZeroAndPi) {
  // theta = 0: two identical frames from the same encoder output.
  const Tensor z = torch::tensor({0.3f, -1.0f, 0.4f, 0.9f, 0.2f, -0.5f});
  const Tensor g0 = grad_of(z, [](const Tensor& x) {
    const Tensor R = tr::s2s2_to_rotation(x);
    return tr::body_angular_velocity(R, R, 1e-3).pow(2).sum() + tr::body_angular_velocity(R, R, 1e-3).sum();
  });
  EXPECT_TRUE(all_finite(g0)) << g0;
  // Near and at theta = pi, and at tiny angles: the gradient of every
  // component of log(R0^T R1) with respect to R1's rotation vector is finite.
  const Eigen::Vector3d axis(0.2, 0.7, -0.4);
  for (double theta : {1e-7, 1e-4, M_PI - 1e-2, M_PI - 1e-4, M_PI - 1e-6, M_PI}) {
    const Tensor R0 = to_tensor(rotation_about(Eigen::Vector3d(1, 2, 3), 0.7));
    const Tensor R1 = torch::matmul(R0, to_tensor(rotation_about(axis, theta)));
    for (int comp = 0; comp < 3; ++comp) {
      const Tensor g = grad_of(R1, [&](const Tensor& x) { return tr::body_angular_velocity(R0, x, 1.0)[comp]; });
      EXPECT_TRUE(all_finite(g)) << "theta " << theta << " component " << comp << "\n" << g;
    }
  }
}

TEST(TrainerSo3, LogMapGradientMatchesFiniteDifferences) {
  // d log(R exp(hat(e))) / de at e = 0 for generic R, in double.
  const Eigen::Vector3d axis(0.6, -0.3, 0.7);
  for (double theta : {0.4, 2.5}) {  // one point on each branch
    const Tensor R = to_tensor(rotation_about(axis, theta)).to(torch::kFloat64);
    auto f = [&](const Tensor& e) {
      const Tensor zero = torch::zeros({}, torch::kFloat64);
      const Tensor Kx = torch::stack({torch::stack({zero, -e[2], e[1]}), torch::stack({e[2], zero, -e[0]}),
                                      torch::stack({-e[1], e[0], zero})});
      return tr::so3_log(torch::matmul(R, torch::matrix_exp(Kx)));
    };
    for (int comp = 0; comp < 3; ++comp) {
      const Tensor e0 = torch::zeros({3}, torch::kFloat64);
      const Tensor g = grad_of(e0, [&](const Tensor& e) { return f(e)[comp]; });
      for (int j = 0; j < 3; ++j) {
        Tensor ep = e0.clone(), em = e0.clone();
        ep[j] += 1e-6;
        em[j] -= 1e-6;
        const double fd = (f(ep)[comp].item<double>() - f(em)[comp].item<double>()) / 2e-6;
        EXPECT_NEAR(g[j].item<double>(), fd, 1e-5) << "theta " << theta << " comp " << comp << " j " << j;
      }
    }
  }
}

TEST(TrainerSo3, ModelGradientsFiniteOnIdenticalFrames) {
  torch::manual_seed(3);
  auto model = tr::make_model(tr::ModelKind::kSo3, 1e-3, 1);
  model->train();
  // A window of 4 identical frames (theta = 0 between every pair), batch 2.
  const Tensor frame = torch::rand({1, 1, 3, 28, 28});
  const Tensor windows = frame.expand({2, 4, 3, 28, 28}).contiguous();
  const tr::LossTerms terms = tr::compute_losses(*model, windows, tr::LossWeights{});
  terms.total.backward();
  for (const auto& p : model->named_parameters()) {
    ASSERT_TRUE(p.value().grad().defined()) << p.key();
    EXPECT_TRUE(all_finite(p.value().grad())) << p.key();
  }
  EXPECT_TRUE(std::isfinite(terms.total.item<float>()));
}

TEST(TrainerSo3, LearnedInertiaIsPositiveDefiniteWithUnitTrace) {
  torch::manual_seed(5);
  for (int i = 0; i < 20; ++i) {
    tr::Inertia inertia;
    torch::NoGradGuard g;
    for (auto& p : inertia->parameters()) p.mul_(5.0);  // far from the start
    const Tensor J = inertia->J();
    EXPECT_NEAR(J.trace().item<float>(), 1.0f, 1e-5f);
    EXPECT_LT(max_abs_diff(J, J.transpose(0, 1)), 1e-7f);
    EXPECT_GT(std::get<0>(torch::linalg::eigh(J.to(torch::kFloat64), "L")).min().item<double>(), 0.0);
  }
}

TEST(TrainerSo3, DecoderShapeAndNoTargetInput) {
  torch::manual_seed(6);
  for (auto kind : {tr::ModelKind::kSo3, tr::ModelKind::kLstm, tr::ModelKind::kNode}) {
    auto model = tr::make_model(kind, 1e-3, 1);
    model->eval();
    torch::NoGradGuard g;
    const Tensor R = tr::s2s2_to_rotation(torch::randn({3, 6}));
    EXPECT_EQ(model->decode(R).sizes(), (std::vector<int64_t>{3, 3, 28, 28}));
    // Frame 1 a small rotation (0.05 rad) after frame 0.
    const Tensor R0 = torch::matmul(R, tr::quat_to_matrix(torch::tensor({0.9997f, 0.0f, 0.025f, 0.0f})).transpose(0, 1));
    const tr::LatentRollout roll = model->predict(R0, R, 7);
    EXPECT_EQ(roll.inertial_R_body.sizes(), (std::vector<int64_t>{3, 7, 3, 3}));
    // Predicted latents are rotations.
    const Tensor RtR = torch::matmul(roll.inertial_R_body.transpose(-1, -2), roll.inertial_R_body);
    EXPECT_LT(max_abs_diff(RtR, torch::eye(3).expand_as(RtR)), 1e-5f) << tr::model_kind_name(kind);
  }
}

}  // namespace
