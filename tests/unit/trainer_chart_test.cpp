// The label-free chart of SO(3) (chart.h, chart_detail.h): the projection
// onto SO(3), the image features and symmetry measure, the nearest-neighbour
// search, the graph and its eigenvectors, the recovery of rotations from a
// linear image of them, the in-plane rotation test, and the whole pipeline
// on a small rendered dataset.
#include <gtest/gtest.h>
#include <torch/torch.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "alignment.h"
#include "chart.h"
#include "chart_detail.h"
#include "dataset.h"
#include "npy.h"
#include "test_support.h"
#include "trainer_test_data.h"

namespace {
namespace fs = std::filesystem;
namespace ch = rbd::trainer::chart;
using torch::Tensor;

constexpr double kRadToDeg = 180.0 / M_PI;

std::vector<Eigen::Matrix3d> random_rotations(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<Eigen::Matrix3d> out;
  for (int i = 0; i < n; ++i) out.push_back(rbd_test::random_quaternion(rng).toRotationMatrix());
  return out;
}

Tensor to_tensor(const std::vector<Eigen::Matrix3d>& Rs) {
  Tensor t = torch::empty({static_cast<std::int64_t>(Rs.size()), 3, 3}, torch::kFloat64);
  auto a = t.accessor<double, 3>();
  for (std::size_t i = 0; i < Rs.size(); ++i)
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) a[static_cast<std::int64_t>(i)][r][c] = Rs[i](r, c);
  return t;
}

std::vector<Eigen::Matrix3d> to_matrices(const Tensor& t) {
  const Tensor c = t.to(torch::kFloat64).contiguous();
  auto a = c.accessor<double, 3>();
  std::vector<Eigen::Matrix3d> out(static_cast<std::size_t>(c.size(0)));
  for (std::size_t i = 0; i < out.size(); ++i)
    for (int r = 0; r < 3; ++r)
      for (int col = 0; col < 3; ++col) out[i](r, col) = a[static_cast<std::int64_t>(i)][r][col];
  return out;
}

double max_abs(const Tensor& t) { return t.abs().max().item<double>(); }

// exp of each rotation vector row of w (N, 3) float64: (N, 3, 3).
Tensor exp_rotations(const Tensor& w) {
  const Tensor c = w.contiguous();
  std::vector<Eigen::Matrix3d> out;
  for (std::int64_t i = 0; i < c.size(0); ++i) {
    const Eigen::Vector3d v(c[i][0].item<double>(), c[i][1].item<double>(), c[i][2].item<double>());
    out.push_back(v.norm() == 0.0 ? Eigen::Matrix3d::Identity() : Eigen::AngleAxisd(v.norm(), v.normalized()).toRotationMatrix());
  }
  return to_tensor(out);
}

Eigen::Matrix3d rz(double deg) { return Eigen::AngleAxisd(deg / kRadToDeg, Eigen::Vector3d::UnitZ()).toRotationMatrix(); }

class Chart : public ::testing::Test {
 protected:
  void SetUp() override {
    torch::set_num_threads(1);
    torch::manual_seed(3);
  }
};

TEST_F(Chart, ProjectToSo3GivesTheNearestRotation) {
  const Tensor M = torch::randn({200, 3, 3}, torch::kFloat64);
  const Tensor R = ch::project_to_so3(M);
  ASSERT_EQ(R.sizes(), M.sizes());
  const Tensor I = torch::eye(3, torch::kFloat64).expand({200, 3, 3});
  EXPECT_LT(max_abs(torch::matmul(R.transpose(1, 2), R) - I), 1e-12);
  EXPECT_LT(max_abs(torch::linalg::det(R) - 1.0), 1e-12);
  // The nearest rotation: no rotation near R is nearer to M.
  const std::vector<Eigen::Matrix3d> Ms = to_matrices(M), Rs = to_matrices(R);
  std::mt19937_64 rng(4);
  for (std::size_t i = 0; i < 20; ++i) {
    for (int j = 0; j < 20; ++j) {
      const Eigen::Matrix3d nudged =
          Rs[i] * Eigen::AngleAxisd(0.05, rbd_test::random_unit_vector(rng)).toRotationMatrix();
      EXPECT_LE((Ms[i] - Rs[i]).norm(), (Ms[i] - nudged).norm() + 1e-12);
    }
  }
  // The identity on rotations.
  const Tensor Q = to_tensor(random_rotations(100, 5));
  EXPECT_LT(max_abs(ch::project_to_so3(Q) - Q), 1e-12);
  // A reflection: the sign is fixed on the axis of the smallest singular value.
  const Tensor D = torch::diag(torch::tensor({2.0, 3.0, -4.0}, torch::kFloat64));
  EXPECT_LT(max_abs(ch::project_to_so3(D) - torch::diag(torch::tensor({-1.0, 1.0, -1.0}, torch::kFloat64))), 1e-12);
}

TEST_F(Chart, QuaternionFromMatrixRoundTrips) {
  std::mt19937_64 rng(6);
  std::vector<Eigen::Matrix3d> Rs;
  std::vector<Eigen::Quaterniond> qs;
  for (int i = 0; i < 300; ++i) {
    Eigen::Quaterniond q = rbd_test::random_quaternion(rng);
    if (q.w() < 0) q.coeffs() *= -1.0;
    qs.push_back(q);
    Rs.push_back(q.toRotationMatrix());
  }
  const Tensor q = ch::quaternion_from_matrix(to_tensor(Rs));
  ASSERT_EQ(q.size(1), 4);
  for (int i = 0; i < 300; ++i) {
    EXPECT_NEAR(q[i][0].item<double>(), qs[i].w(), 1e-9);
    EXPECT_NEAR(q[i][1].item<double>(), qs[i].x(), 1e-9);
    EXPECT_NEAR(q[i][2].item<double>(), qs[i].y(), 1e-9);
    EXPECT_NEAR(q[i][3].item<double>(), qs[i].z(), 1e-9);
    const double qq[4] = {q[i][0].item<double>(), q[i][1].item<double>(), q[i][2].item<double>(), q[i][3].item<double>()};
    EXPECT_LT((rbd::host::quat_to_matrix_d(qq) - Rs[i]).norm(), 1e-9);
  }
}

TEST_F(Chart, CentralAsymmetryAndChroma) {
  // Centrally symmetric: equal under the half turn (both axes flipped), not under either mirror.
  Tensor x = torch::zeros({1, 8, 8, 3});
  x[0][1][2][0] = 0.8;
  x[0][6][5][0] = 0.8;
  x[0][3][3][1] = 0.5;
  x[0][4][4][1] = 0.5;
  EXPECT_LT(ch::central_asymmetry(x).item<float>(), 1e-6f);
  Tensor r = torch::rand({1, 8, 8, 3});
  EXPECT_LT(ch::central_asymmetry(r + r.flip({1, 2})).item<float>(), 1e-6f);
  // One lit pixel: |x - rot180 x| / |x| = sqrt(2).
  Tensor a = torch::zeros({1, 8, 8, 3});
  a[0][1][2][0] = 0.8;
  EXPECT_NEAR(ch::central_asymmetry(a).item<float>(), std::sqrt(2.0f), 1e-5f);
  // Mirror-symmetric about one axis only is not centrally symmetric.
  Tensor m = torch::zeros({1, 8, 8, 3});
  m[0][1][2][0] = 0.8;
  m[0][1][5][0] = 0.8;
  EXPECT_GT(ch::central_asymmetry(m).item<float>(), 0.5f);

  Tensor p = torch::zeros({1, 1, 4, 3});
  p[0][0][0][0] = 0.3;                                                   // dim red -> red
  p[0][0][2] = torch::tensor({0.5f, 0.25f, 0.0f});                       // the ratios are kept
  p[0][0][3] = torch::tensor({0.03f, 0.01f, 0.0f});                      // below 0.04: black
  const Tensor c = ch::chroma_features(p);
  EXPECT_LT(max_abs(c[0][0][0] - torch::tensor({1.0f, 0.0f, 0.0f})), 1e-6);
  EXPECT_EQ(max_abs(c[0][0][1]), 0.0);                                   // black stays black
  EXPECT_LT(max_abs(c[0][0][2] - torch::tensor({1.0f, 0.5f, 0.0f})), 1e-6);
  EXPECT_EQ(max_abs(c[0][0][3]), 0.0);
  // Features: x / 255 flattened, or its chroma.
  Tensor u8 = torch::zeros({2, 1, 2, 3}, torch::kUInt8);
  u8[0][0][1][0] = 51;
  const Tensor rgb = ch::image_features(u8, "rgb"), chroma = ch::image_features(u8, "chroma");
  ASSERT_EQ(rgb.sizes(), (std::vector<std::int64_t>{2, 6}));
  EXPECT_NEAR(rgb[0][3].item<float>(), 0.2f, 1e-6f);
  EXPECT_NEAR(chroma[0][3].item<float>(), 1.0f, 1e-6f);
  EXPECT_THROW(ch::image_features(u8, "hsv"), std::runtime_error);
  // The pixel loop agrees with chroma_features on x / 255.
  const Tensor many = torch::randint(0, 256, {5, 7, 6, 3}, torch::kUInt8);
  const Tensor reference = ch::chroma_features(many.to(torch::kFloat32) / 255.0).reshape({5, -1});
  EXPECT_LT(max_abs(ch::image_features(many, "chroma") - reference), 1e-6);
  EXPECT_LT(max_abs(ch::image_features(many, "rgb") - many.to(torch::kFloat32).reshape({5, -1}) / 255.0), 1e-7);
}

TEST_F(Chart, BlurredFeatures) {
  // One lit pixel inside a 9 x 9 image: the blur keeps its mass, spreads it
  // the same way along both axes, and falls off with distance.
  Tensor u8 = torch::zeros({1, 9, 9, 3}, torch::kUInt8);
  u8[0][4][4][1] = 255;
  const Tensor plain = ch::image_features(u8, "rgb", 0.0);
  EXPECT_LT(max_abs(plain - ch::image_features(u8, "rgb")), 1e-12);  // 0: no blur
  const Tensor b = ch::image_features(u8, "rgb", 1.0).reshape({9, 9, 3});
  EXPECT_NEAR(b.sum().item<float>(), 1.0f, 1e-5f);
  EXPECT_NEAR(b.select(2, 1).sum().item<float>(), 1.0f, 1e-5f);      // the green channel only
  EXPECT_EQ(max_abs(b.select(2, 0)), 0.0);
  const float centre = b[4][4][1].item<float>(), side = b[4][5][1].item<float>(), corner = b[5][5][1].item<float>();
  EXPECT_NEAR(centre, 0.39905f * 0.39905f, 1e-5f);                     // the centre tap of 7, normalised, squared
  EXPECT_FLOAT_EQ(side, b[5][4][1].item<float>());
  EXPECT_FLOAT_EQ(side, b[3][4][1].item<float>());
  EXPECT_GT(centre, side);
  EXPECT_GT(side, corner);
  EXPECT_GT(corner, 0.0f);
  // The Gaussian is isotropic, so blurring commutes with the in-plane turn
  // that the rotation test applies.
  const Tensor many = torch::randint(0, 256, {3, 8, 8, 3}, torch::kUInt8);
  const Tensor turned_then_blurred = ch::image_features(ch::rot90_images(many), "chroma", 1.5);
  const Tensor blurred_then_turned =
      ch::rot90_images(ch::image_features(many, "chroma", 1.5).reshape({3, 8, 8, 3})).reshape({3, -1});
  EXPECT_LT(max_abs(turned_then_blurred - blurred_then_turned), 1e-6);
}

TEST_F(Chart, Rot90MatchesNumpy) {
  // numpy.rot90(x, 1, axes=(1, 2)): out[r][c] = x[c][W-1-r], shape (N, W, H, C).
  const std::int64_t H = 3, W = 4;
  const Tensor x = torch::arange(2 * H * W * 3, torch::kFloat32).reshape({2, H, W, 3});
  const Tensor y = ch::rot90_images(x);
  ASSERT_EQ(y.sizes(), (std::vector<std::int64_t>{2, W, H, 3}));
  for (std::int64_t n = 0; n < 2; ++n)
    for (std::int64_t r = 0; r < W; ++r)
      for (std::int64_t c = 0; c < H; ++c)
        for (std::int64_t k = 0; k < 3; ++k)
          EXPECT_EQ(y[n][r][c][k].item<float>(), x[n][c][W - 1 - r][k].item<float>());
}

TEST_F(Chart, NearestNeighboursMatchBruteForce) {
  const std::int64_t n = 150, d = 6, k = 7;
  const Tensor X = torch::randn({n, d});
  const ch::Neighbours nb = ch::nearest_neighbours(X, k, 64);  // several blocks
  ASSERT_EQ(nb.index.sizes(), (std::vector<std::int64_t>{n, k}));
  auto xa = X.accessor<float, 2>();
  for (std::int64_t i = 0; i < n; ++i) {
    std::vector<std::pair<double, std::int64_t>> all;
    for (std::int64_t j = 0; j < n; ++j) {
      if (j == i) continue;
      double s = 0;
      for (std::int64_t c = 0; c < d; ++c) s += (double(xa[i][c]) - xa[j][c]) * (double(xa[i][c]) - xa[j][c]);
      all.emplace_back(s, j);
    }
    std::sort(all.begin(), all.end());
    for (std::int64_t m = 0; m < k; ++m) {
      EXPECT_EQ(nb.index[i][m].item<std::int64_t>(), all[static_cast<std::size_t>(m)].second) << i << " " << m;
      EXPECT_NEAR(nb.dist2[i][m].item<float>(), all[static_cast<std::size_t>(m)].first, 1e-4);
    }
  }
  // nearest_of: the nearest row of X for each query.
  const Tensor Q = torch::randn({40, d});
  const Tensor near = ch::nearest_of(Q, X, {}, 16);
  const Tensor brute = torch::cdist(Q, X).argmin(1);
  EXPECT_TRUE(torch::equal(near, brute));
  EXPECT_THROW(ch::nearest_neighbours(X, n, 64), std::runtime_error);
}

TEST_F(Chart, AffinityComponentsAndEigenvectorsOfARing) {
  // Two rings of 40 and 30 nodes, each node's neighbours the two next to it (k = 2).
  const std::int64_t a = 40, b = 30, n = a + b;
  ch::Neighbours nb{torch::empty({n, 2}, torch::kInt64), torch::ones({n, 2})};
  for (std::int64_t i = 0; i < n; ++i) {
    const std::int64_t base = i < a ? 0 : a, size = i < a ? a : b, j = i - base;
    nb.index[i][0] = base + (j + 1) % size;
    nb.index[i][1] = base + (j + size - 1) % size;
  }
  const Tensor W = ch::affinity(nb, true);
  EXPECT_LT(max_abs(W - W.t()), 0.0 + 1e-15);
  EXPECT_NEAR(W[0][1].item<double>(), std::exp(-1.0), 1e-12);
  EXPECT_EQ(W[0][2].item<double>(), 0.0);
  EXPECT_EQ((W > 0).sum().item<std::int64_t>(), 2 * n);
  const auto [label, count] = ch::connected_components(W);
  EXPECT_EQ(count, 2);
  for (std::int64_t i = 0; i < n; ++i) EXPECT_EQ(label[static_cast<std::size_t>(i)], i < a ? 0 : 1);
  // One ring: eigenvalues of D^-1/2 W D^-1/2 are cos(2 pi m / a), each twice.
  const Tensor ring = W.slice(0, 0, a).slice(1, 0, a);
  const ch::Eigenvectors e = ch::laplacian_eigenvectors(ring, 4);
  ASSERT_EQ(e.gaps.size(0), 5);
  ASSERT_EQ(e.E.sizes(), (std::vector<std::int64_t>{a, 4}));
  const double g1 = 1 - std::cos(2 * M_PI / a), g2 = 1 - std::cos(4 * M_PI / a);
  const double expected[5] = {0.0, g1, g1, g2, g2};
  for (int m = 0; m < 5; ++m) EXPECT_NEAR(e.gaps[m].item<double>(), expected[m], 1e-8);  // degree + 1e-9
  EXPECT_LT(max_abs(e.E.pow(2).mean(0) - 1.0), 1e-9);
  // Not the constant: each column is orthogonal to it (equal degrees).
  EXPECT_LT(max_abs(e.E.sum(0)), 1e-6);
  // The dense decomposition and the iterative one agree on a k-NN graph of
  // points on a sphere: 1 + 3 + 5 eigenvalues (l = 0, 1, 2) cut at the gap to l = 3.
  Tensor P = torch::randn({900, 3});
  P = P / P.norm(2, 1, true);
  const Tensor G = ch::affinity(ch::nearest_neighbours(P, 10), true);
  ASSERT_EQ(ch::connected_components(G).second, 1);
  const ch::Eigenvectors dense = ch::laplacian_eigenvectors(G, 8, true);
  const ch::Eigenvectors sparse = ch::laplacian_eigenvectors(G, 8, false);
  EXPECT_LT(max_abs(dense.gaps - sparse.gaps), 1e-9);
  EXPECT_GT(dense.gaps[9 - 1].item<double>(), 0.0);
  EXPECT_LT(dense.gaps[3].item<double>() / dense.gaps[4].item<double>(), 0.6);  // l = 1 below l = 2
  for (std::int64_t cut : {3, 8}) {
    const Tensor Qd = std::get<0>(torch::linalg::qr(dense.E.slice(1, 0, cut)));
    const Tensor Qs = std::get<0>(torch::linalg::qr(sparse.E.slice(1, 0, cut)));
    EXPECT_NEAR(torch::mm(Qd.t(), Qs).pow(2).sum().item<double>(), static_cast<double>(cut), 1e-6);  // one subspace
  }
  // Mutual keeps an edge only if both directions exist; otherwise either will do.
  ch::Neighbours one{torch::tensor({{1}, {2}, {0}}, torch::kInt64), torch::ones({3, 1})};
  EXPECT_EQ((ch::affinity(one, true) > 0).sum().item<std::int64_t>(), 0);
  EXPECT_EQ((ch::affinity(one, false) > 0).sum().item<std::int64_t>(), 6);
}

TEST_F(Chart, ChartFromEmbeddingRecoversRotations) {
  const std::vector<Eigen::Matrix3d> truth = random_rotations(500, 7);
  const Tensor vecR = to_tensor(truth).reshape({-1, 9});
  // An invertible mix of the nine entries, columns of about unit RMS, and a little noise.
  // A = U diag(0.5 .. 2) V^T: condition number 4.
  const Tensor U = std::get<0>(torch::linalg::qr(torch::randn({9, 9}, torch::kFloat64)));
  const Tensor V = std::get<0>(torch::linalg::qr(torch::randn({9, 9}, torch::kFloat64)));
  const Tensor A = torch::mm(torch::mm(U, torch::diag(torch::linspace(0.5, 2.0, 9, torch::kFloat64))), V.t());
  Tensor E = torch::mm(vecR, A);
  E = E / E.pow(2).mean(0).sqrt();
  // Without noise the rotations come back exactly.
  const ch::Chart exact = ch::chart_from_embedding(E, 10, 60, 1);
  EXPECT_LT(exact.residual, 1e-8);
  EXPECT_LT(std::min(rbd::host::align_attitudes(to_matrices(exact.R), truth).median_rad,
                     rbd::host::align_attitudes(to_matrices(exact.R.transpose(1, 2)), truth).median_rad) * kRadToDeg,
            1e-3);
  E = E + 0.01 * torch::randn_like(E);
  const ch::Chart c = ch::chart_from_embedding(E, 10, 60, 1);
  ASSERT_EQ(c.R.sizes(), (std::vector<std::int64_t>{500, 3, 3}));
  EXPECT_LT(c.residual, 0.05);
  // A linear image of vec R is also one of vec R^T: either may come out.
  const double direct = rbd::host::align_attitudes(to_matrices(c.R), truth).median_rad * kRadToDeg;
  const double inverse =
      rbd::host::align_attitudes(to_matrices(c.R.transpose(1, 2)), truth).median_rad * kRadToDeg;
  EXPECT_LT(std::min(direct, inverse), 2.0) << direct << " " << inverse;
  EXPECT_GT(std::max(direct, inverse), 20.0);
  // Seeded: the same result again.
  EXPECT_TRUE(torch::equal(ch::chart_from_embedding(E, 10, 60, 1).R, c.R));
  // Random columns carry no rotation: the residual is large.
  EXPECT_GT(ch::chart_from_embedding(torch::randn({500, 9}, torch::kFloat64), 3, 30, 1).residual, 10 * c.residual);
}

TEST_F(Chart, RotationConsistencyTellsLeftFromRight) {
  // A set closed under R -> Rz(90) R; turned(i) = the element nearest Rz(90) S_i.
  const std::vector<Eigen::Matrix3d> base = random_rotations(150, 8);
  std::vector<Eigen::Matrix3d> set, turned_targets;
  for (int m = 0; m < 4; ++m)
    for (const Eigen::Matrix3d& R : base) set.push_back(rz(90.0 * m) * R);
  for (const Eigen::Matrix3d& S : set) turned_targets.push_back(rz(90.0) * S);
  const Tensor S = to_tensor(set);
  const Tensor turned = ch::nearest_of(to_tensor(turned_targets).reshape({-1, 9}), S.reshape({-1, 9}));
  for (std::int64_t i = 0; i < 150; ++i) EXPECT_EQ(turned[i].item<std::int64_t>(), i + 150);
  const auto [left, right] = ch::rotation_consistency(S, turned);
  EXPECT_LT(left, 1e-4);
  EXPECT_GT(right, 30.0);
  // The inverses: there the turn is a right multiplication.
  const auto [left_t, right_t] = ch::rotation_consistency(S.transpose(1, 2).contiguous(), turned);
  EXPECT_GT(left_t, 30.0);
  EXPECT_LT(right_t, 1e-4);
  // Under fixed frame changes on both sides the left test still holds (G = A Rz(90) A^T).
  const Eigen::Matrix3d Af = random_rotations(2, 9)[0], Cf = random_rotations(2, 9)[1];
  std::vector<Eigen::Matrix3d> moved;
  for (const Eigen::Matrix3d& R : set) moved.push_back(Af * R * Cf);
  EXPECT_LT(ch::rotation_consistency(to_tensor(moved), turned).first, 1e-4);
}

TEST(ChartChoice, RanksTheRotationTestAndTheResidual) {
  using rbd::trainer::ChartCandidate;
  auto cand = [](int K, const char* kind, double residual, double left) {
    ChartCandidate c;
    c.K = K;
    c.kind = kind;
    c.residual = residual;
    c.left_deg = left;
    return c;
  };
  // The numbers of the prism (seed 0): K 9 has the lowest left residual but the
  // worst map; K 12 is second on both and wins.
  const std::vector<ChartCandidate> prism = {
      cand(9, "chart", 0.374, 92.0),  cand(9, "inverse", 0.374, 21.9),  cand(11, "chart", 0.309, 90.5),
      cand(11, "inverse", 0.309, 24.6), cand(12, "chart", 0.287, 24.0), cand(12, "inverse", 0.287, 91.6),
      cand(16, "chart", 0.280, 88.7), cand(16, "inverse", 0.280, 34.6)};
  EXPECT_EQ(ch::choose_candidate(prism), 4);
  // Each K takes the orientation the rotation test prefers, whatever the order.
  EXPECT_EQ(ch::choose_candidate({cand(9, "chart", 0.3, 80.0), cand(9, "inverse", 0.3, 20.0)}), 1);
  EXPECT_EQ(ch::choose_candidate({cand(9, "chart", 0.3, 20.0), cand(9, "inverse", 0.3, 80.0)}), 0);
  // A tie of rank sums goes to the lower left residual.
  EXPECT_EQ(ch::choose_candidate({cand(9, "chart", 0.2, 30.0), cand(10, "chart", 0.3, 25.0)}), 1);
  EXPECT_THROW(ch::choose_candidate({}), std::runtime_error);
  // With the temporal test on every candidate, its lowest wins among each K's
  // preferred orientation: the cube's numbers (seed 0), where the rank sum
  // picked K 12 inverse (62.8 deg from the truth) and K 10 is 20.9 deg.
  auto timed = [&](int K, const char* kind, double residual, double left, double temporal) {
    ChartCandidate c = cand(K, kind, residual, left);
    c.temporal_deg = temporal;
    return c;
  };
  const std::vector<ChartCandidate> cube = {
      timed(9, "chart", 0.386, 30.3, 20.0), timed(9, "inverse", 0.386, 88.2, 20.0),
      timed(10, "chart", 0.359, 28.0, 18.0), timed(10, "inverse", 0.359, 87.9, 18.0),
      timed(12, "chart", 0.245, 87.2, 40.0), timed(12, "inverse", 0.245, 27.6, 40.0)};
  EXPECT_EQ(ch::choose_candidate(cube), 2);
  // The orientation still comes from the rotation test, not the temporal one.
  EXPECT_EQ(ch::choose_candidate({timed(9, "chart", 0.3, 80.0, 10.0), timed(9, "inverse", 0.3, 20.0, 30.0)}), 1);
  // A tie goes to the lower left residual; one candidate without triplets falls back to the ranks.
  EXPECT_EQ(ch::choose_candidate({timed(9, "chart", 0.2, 30.0, 15.0), timed(10, "chart", 0.3, 25.0, 15.0)}), 1);
  EXPECT_EQ(ch::choose_candidate({timed(9, "chart", 0.2, 30.0, 5.0), timed(10, "chart", 0.3, 25.0, -1.0)}), 1);
}

TEST(ChartTemporal, IsZeroAtAConstantBodyRateTheSameForTheInverseAndLargeForAScrambledChart) {
  // Three trajectories of 6 frames each at constant body rates: R_t = R_0 exp(t w).
  torch::manual_seed(4);
  std::vector<torch::Tensor> frames;
  std::vector<std::int64_t> triplet_list;
  for (int k = 0; k < 3; ++k) {
    const torch::Tensor R0 = ch::project_to_so3(torch::randn({1, 3, 3}, torch::kFloat64));
    const torch::Tensor w = 0.5 * torch::randn({3}, torch::kFloat64);
    for (int t = 0; t < 6; ++t) {
      frames.push_back(torch::matmul(R0, exp_rotations((w * static_cast<double>(t)).unsqueeze(0))).squeeze(0));
      if (t >= 2) triplet_list.insert(triplet_list.end(), {6 * k + t - 2, 6 * k + t - 1, 6 * k + t});
    }
  }
  const torch::Tensor R = torch::stack(frames);
  const torch::Tensor triplets = torch::tensor(triplet_list, torch::kInt64).reshape({-1, 3});
  EXPECT_LT(ch::temporal_consistency(R, triplets), 1e-4);
  // A left and a right fixed rotation change nothing; the inverse scores as the chart.
  const torch::Tensor A = ch::project_to_so3(torch::randn({3, 3}, torch::kFloat64));
  const torch::Tensor C = ch::project_to_so3(torch::randn({3, 3}, torch::kFloat64));
  torch::manual_seed(5);
  const torch::Tensor wobbly = torch::matmul(R, exp_rotations(0.05 * torch::randn({R.size(0), 3}, torch::kFloat64)));
  const double base = ch::temporal_consistency(wobbly, triplets);
  EXPECT_GT(base, 0.5);
  EXPECT_NEAR(ch::temporal_consistency(torch::matmul(torch::matmul(A, wobbly), C.t()), triplets), base, 1e-6);
  EXPECT_NEAR(ch::temporal_consistency(wobbly.transpose(1, 2).contiguous(), triplets), base, 1e-6);
  // The same attitudes in a shuffled order along the trajectories score far worse.
  const torch::Tensor shuffled = wobbly.index_select(0, torch::randperm(R.size(0), torch::kInt64));
  EXPECT_GT(ch::temporal_consistency(shuffled, triplets), 10.0 * base);
  EXPECT_EQ(ch::temporal_consistency(R, torch::zeros({0, 3}, torch::kInt64)), -1.0);
}

TEST(ChartMedian, MeanOfTheMiddleTwo) {
  EXPECT_EQ(ch::median({3.0, 1.0, 2.0}), 2.0);
  EXPECT_EQ(ch::median({4.0, 1.0, 3.0, 2.0}), 2.5);
}

// The whole pipeline on the blob renders of trainer_test_data.h: the images
// determine the attitude, the in-plane turn is a left multiplication by
// Rz(90), so the chart must find the attitudes up to fixed rotations.
TEST(ChartPipeline, ChartsARenderedDataset) {
  torch::set_num_threads(1);
  const fs::path dir = fs::temp_directory_path() / ("rbd_chart_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  rbd_test::TinyDataset spec;
  spec.n = 1000;
  spec.steps = 2;
  spec.seed = 3;
  rbd_test::write_tiny_dataset((dir / "data").string(), spec);
  rbd::trainer::ChartOptions o;
  o.data_dir = (dir / "data").string();
  o.out_dir = (dir / "chart").string();
  o.frame_stride = 1;
  o.eigenvectors = {9, 12};
  o.starts = 4;
  o.iterations = 40;
  o.score = true;
  o.quiet = true;
  const rbd::trainer::ChartReport r = rbd::trainer::build_chart(o);
  const rbd::trainer::Split split = rbd::trainer::make_split(spec.n, 0);
  EXPECT_EQ(r.frames_sampled, static_cast<std::int64_t>(split.train.size()) * 3);
  EXPECT_LE(r.frames_kept, r.frames_sampled);
  EXPECT_LE(r.frames_charted, r.frames_kept);
  EXPECT_GT(r.frames_charted, r.frames_sampled * 9 / 10);
  ASSERT_EQ(r.candidates.size(), 4u);
  ASSERT_GE(r.chosen, 0);
  const rbd::trainer::ChartCandidate& c = r.candidates[static_cast<std::size_t>(r.chosen)];
  for (const rbd::trainer::ChartCandidate& other : r.candidates) EXPECT_LE(c.left_deg, other.left_deg);
  // The turn is Rz(90) on the left of the true attitudes (up to the sampling of SO(3)).
  EXPECT_LT(r.truth_left_deg, 15.0);
  EXPECT_GT(r.truth_right_deg, 60.0);
  // The label-free choice takes the chart, not its inverse (which is far off), and it is
  // roughly right: a coarse graph of ~2,000 frames gives errors of some 20-30 degrees.
  const rbd::trainer::ChartCandidate& partner = r.candidates[static_cast<std::size_t>(r.chosen ^ 1)];
  EXPECT_EQ(partner.K, c.K);
  EXPECT_LT(c.error_deg + 20.0, partner.error_deg) << r.json.dump(2);
  EXPECT_LT(r.charted_error_deg, 35.0);
  EXPECT_LT(r.val_error_deg, 40.0);

  const rbd::host::NpyFile q((dir / "chart" / "chart.npy").string());
  ASSERT_EQ(q.dtype(), rbd::host::NpyDtype::kFloat64);
  ASSERT_EQ(q.shape(), (std::vector<std::int64_t>{spec.n, spec.steps + 1, 4}));
  const double* p = q.as_float64();
  for (std::int64_t i = 0; i < q.element_count() / 4; ++i) {
    EXPECT_GE(p[4 * i], 0.0);
    EXPECT_NEAR(p[4 * i] * p[4 * i] + p[4 * i + 1] * p[4 * i + 1] + p[4 * i + 2] * p[4 * i + 2] + p[4 * i + 3] * p[4 * i + 3],
                1.0, 1e-9);
  }
  std::ifstream in(dir / "chart" / "chart.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["chosen"]["K"], c.K);
  EXPECT_EQ(j["candidates"].size(), 4u);
  EXPECT_EQ(j["frames"]["charted"], r.frames_charted);
  EXPECT_TRUE(j["evaluation_only"].is_object());
  EXPECT_EQ(j["eigen_gaps"].size(), 12u);
  // Label-free: the same chart when the true attitudes are scrambled.
  const std::vector<std::int64_t> quat_shape = {spec.n, spec.steps + 1, 4};
  const std::vector<double> scrambled(static_cast<std::size_t>(spec.n) * static_cast<std::size_t>(spec.steps + 1) * 4, 0.5);
  fs::remove(dir / "data" / "quat.npy");  // a new file: the old one may still be mapped
  rbd::host::write_npy((dir / "data" / "quat.npy").string(), rbd::host::NpyDtype::kFloat64, quat_shape, scrambled.data(),
                       scrambled.size() * sizeof(double));
  o.out_dir = (dir / "chart2").string();
  o.score = false;
  const rbd::trainer::ChartReport r2 = rbd::trainer::build_chart(o);
  EXPECT_EQ(r2.chosen, r.chosen);
  EXPECT_TRUE(r2.json["evaluation_only"].is_null());
  const rbd::host::NpyFile q2((dir / "chart2" / "chart.npy").string());
  EXPECT_EQ(std::memcmp(q2.data(), q.data(), q.data_bytes()), 0);
  // Bad options are clear errors.
  o.features = "hsv";
  EXPECT_THROW(rbd::trainer::build_chart(o), std::runtime_error);
  o.features = "rgb";
  o.blur = -1.0;
  EXPECT_THROW(rbd::trainer::build_chart(o), std::runtime_error);
  fs::remove_all(dir);
}

}  // namespace
