// A chart of SO(3) from the images alone (chart.h; scripts/spectral-chart.py
// is the reference implementation of the same steps).
#include "chart.h"

#include <ATen/Parallel.h>
#include <torch/torch.h>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <Eigen/LU>
#include <Eigen/QR>
#include <Eigen/SVD>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <limits>
#include <random>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>
#include <unistd.h>

#include "alignment.h"
#include "atomic_output.h"
#include "chart_detail.h"
#include "dataset.h"
#include "npy.h"

namespace rbd::trainer::chart {

using torch::Tensor;
namespace idx = torch::indexing;

namespace {

constexpr double kDegPerRad = 180.0 / M_PI;

using RowMat3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;

// Standard normal deviates from a fully specified engine (std::mt19937_64)
// by Box-Muller: the same numbers with every standard library, unlike
// std::normal_distribution.
class PortableNormal {
 public:
  explicit PortableNormal(std::uint64_t seed) : engine_(seed) {}
  double operator()() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1 = 0.0;
    do u1 = uniform(); while (u1 <= 0.0);
    const double u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * M_PI * u2);
    has_spare_ = true;
    return r * std::cos(2.0 * M_PI * u2);
  }

 private:
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }  // [0, 1)
  std::mt19937_64 engine_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

// A B^T for float32 rows (m, d) and (n, d): Eigen's blocked product (the
// BLAS that LibTorch links here may be the slow reference one), row blocks
// on LibTorch's threads.
Tensor gram(const Tensor& A_in, const Tensor& B_in) {
  using RowMatF = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  const Tensor A = A_in.to(torch::kFloat32).contiguous(), B = B_in.to(torch::kFloat32).contiguous();
  const std::int64_t m = A.size(0), n = B.size(0), d = A.size(1);
  Tensor out = torch::empty({m, n}, torch::kFloat32);
  const Eigen::Map<const RowMatF> b(B.data_ptr<float>(), n, d);
  const float* a = A.data_ptr<float>();
  float* o = out.data_ptr<float>();
  at::parallel_for(0, m, 64, [&](std::int64_t begin, std::int64_t end) {
    const Eigen::Map<const RowMatF> rows(a + begin * d, end - begin, d);
    Eigen::Map<RowMatF>(o + begin * n, end - begin, n).noalias() = rows * b.transpose();
  });
  return out;
}

using RowMatD = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// A symmetric sparse matrix, rows compressed.
struct Csr {
  std::int64_t n = 0;
  std::vector<std::int64_t> start, col;
  std::vector<double> val;
};

void multiply(const Csr& S, const RowMatD& X, RowMatD& Y) {
  Y.setZero(X.rows(), X.cols());
  for (std::int64_t i = 0; i < S.n; ++i) {
    for (std::int64_t j = S.start[static_cast<std::size_t>(i)]; j < S.start[static_cast<std::size_t>(i + 1)]; ++j) {
      Y.row(i).noalias() += S.val[static_cast<std::size_t>(j)] * X.row(S.col[static_cast<std::size_t>(j)]);
    }
  }
}

Eigen::MatrixXd orthonormal_basis(const RowMatD& Y) {
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr{Eigen::MatrixXd(Y)};
  return qr.householderQ() * Eigen::MatrixXd::Identity(Y.rows(), Y.cols());
}

// The `wanted` largest eigenpairs of a symmetric S whose spectrum lies in
// [-1, 1], by subspace iteration with a Chebyshev filter (degree 20) that
// damps [-1, c], c the least Ritz value of the block, and Rayleigh-Ritz;
// until every wanted residual |S x - theta x| is below 1e-9. Values
// descending.
std::pair<Eigen::VectorXd, Eigen::MatrixXd> top_eigenpairs(const Csr& S, std::int64_t wanted) {
  const std::int64_t n = S.n;
  const std::int64_t b = std::min<std::int64_t>(n, std::max<std::int64_t>(2 * wanted, wanted + 16));
  constexpr int kDegree = 20, kMaxIterations = 500;
  constexpr double kTolerance = 1e-9;
  PortableNormal normal(0x5EED);
  RowMatD X(n, b), Y(n, b), Z(n, b), SY(n, b);
  for (std::int64_t i = 0; i < n; ++i)
    for (std::int64_t j = 0; j < b; ++j) X(i, j) = normal();
  Eigen::VectorXd theta;
  Eigen::MatrixXd Q = orthonormal_basis(X);
  double worst = 0.0;
  for (int it = 0; it <= kMaxIterations; ++it) {
    // Rayleigh-Ritz on span(Q).
    RowMatD SQ;
    multiply(S, RowMatD(Q), SQ);
    const Eigen::MatrixXd H = Q.transpose() * SQ;
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> small(0.5 * (H + H.transpose()));
    theta = small.eigenvalues().reverse();
    const Eigen::MatrixXd V = small.eigenvectors().rowwise().reverse();
    X = Q * V;
    const Eigen::MatrixXd residual = SQ * V.leftCols(wanted) - X.leftCols(wanted) * theta.head(wanted).asDiagonal();
    worst = residual.colwise().norm().maxCoeff();
    if (worst < kTolerance || it == kMaxIterations) break;
    // Chebyshev filter: T_k((S - c) / e) X with [-1, cut] mapped onto [-1, 1].
    const double lo = -1.0, cut = std::min(theta(b - 1), theta(wanted - 1) - 1e-12);
    const double e = std::max(1e-3, (cut - lo) / 2), c = lo + e;
    Y = X;
    multiply(S, X, SY);
    Z = (SY - c * X) / e;
    for (int k = 2; k <= kDegree; ++k) {
      std::swap(Y, Z);  // Y = T_{k-1}, Z = T_{k-2}
      multiply(S, Y, SY);
      Z = 2.0 * (SY - c * Y) / e - Z;
    }
    Q = orthonormal_basis(Z);
  }
  if (!(worst < 1e-6)) {
    throw std::runtime_error("laplacian eigenvectors: no convergence (residual " + std::to_string(worst) + ")");
  }
  return {theta.head(wanted), X.leftCols(wanted)};
}

}  // namespace

Tensor project_to_so3(const Tensor& M) {
  if (M.dim() < 2 || M.size(-1) != 3 || M.size(-2) != 3) {
    throw std::runtime_error("project_to_so3: expected (..., 3, 3), got " + rbd::host::shape_string(M.sizes().vec()));
  }
  const Tensor in = M.to(torch::kFloat64).contiguous().reshape({-1, 3, 3});
  Tensor out = torch::empty_like(in);
  const double* src = in.data_ptr<double>();
  double* dst = out.data_ptr<double>();
  at::parallel_for(0, in.size(0), 256, [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t i = begin; i < end; ++i) {
      const Eigen::Map<const RowMat3> m(src + 9 * i);
      Eigen::JacobiSVD<Eigen::Matrix3d> svd(Eigen::Matrix3d(m), Eigen::ComputeFullU | Eigen::ComputeFullV);
      Eigen::Matrix3d U = svd.matrixU();
      const Eigen::Matrix3d& V = svd.matrixV();
      if ((U * V.transpose()).determinant() < 0.0) U.col(2) *= -1.0;
      Eigen::Map<RowMat3>(dst + 9 * i) = U * V.transpose();
    }
  });
  return out.reshape(M.sizes());
}

Tensor angle_deg(const Tensor& Ra, const Tensor& Rb) {
  const Tensor c = ((Ra * Rb).sum({-2, -1}) - 1.0) / 2.0;
  return torch::acos(c.clamp(-1.0, 1.0)) * kDegPerRad;
}

Tensor chroma_features(const Tensor& x) {
  const Tensor peak = std::get<0>(x.max(-1, /*keepdim=*/true));
  return torch::where(peak > 0.04, x / peak.clamp_min(1e-6), torch::zeros_like(x));
}

namespace {

// One pass of the separable blur over an (H, W, C) image: along W, or along
// H, from src into dst, zero outside the image.
void blur_pass(const float* src, float* dst, const std::vector<float>& w, std::int64_t H, std::int64_t W,
               std::int64_t C, bool along_width) {
  const int radius = static_cast<int>(w.size() / 2);
  const std::int64_t length = along_width ? W : H;
  for (std::int64_t r = 0; r < H; ++r)
    for (std::int64_t c = 0; c < W; ++c)
      for (std::int64_t ch = 0; ch < C; ++ch) {
        float acc = 0.0f;
        for (int d = -radius; d <= radius; ++d) {
          const std::int64_t at = (along_width ? c : r) + d;
          if (at < 0 || at >= length) continue;
          acc += w[d + radius] * src[((along_width ? r : at) * W + (along_width ? at : c)) * C + ch];
        }
        dst[(r * W + c) * C + ch] = acc;
      }
}

}  // namespace

void gaussian_blur_hwc(Tensor& x, double sigma_px) {
  if (!(sigma_px > 0.0)) return;
  if (x.scalar_type() != torch::kFloat32 || x.dim() != 4 || !x.is_contiguous()) {
    throw std::runtime_error("gaussian_blur_hwc: expected contiguous float32 (N, H, W, C)");
  }
  const int radius = static_cast<int>(std::ceil(3.0 * sigma_px));
  std::vector<float> w(2 * radius + 1);
  double total = 0.0;
  for (int d = -radius; d <= radius; ++d) total += std::exp(-0.5 * d * d / (sigma_px * sigma_px));
  for (int d = -radius; d <= radius; ++d) {
    w[d + radius] = static_cast<float>(std::exp(-0.5 * d * d / (sigma_px * sigma_px)) / total);
  }
  const std::int64_t n = x.size(0), H = x.size(1), W = x.size(2), C = x.size(3);
  float* base = x.data_ptr<float>();
  at::parallel_for(0, n, 16, [&](std::int64_t begin, std::int64_t end) {
    std::vector<float> tmp(static_cast<std::size_t>(H * W * C));
    for (std::int64_t i = begin; i < end; ++i) {
      float* img = base + i * H * W * C;
      blur_pass(img, tmp.data(), w, H, W, C, /*along_width=*/true);
      blur_pass(tmp.data(), img, w, H, W, C, /*along_width=*/false);
    }
  });
}

Tensor image_features(const Tensor& images_u8, const std::string& kind, double blur_px) {
  if (kind != "chroma" && kind != "rgb") throw std::runtime_error("features must be chroma or rgb, got '" + kind + "'");
  const Tensor u8 = images_u8.to(torch::kUInt8).contiguous();
  if (u8.size(-1) != 3) throw std::runtime_error("image_features: expected (N, H, W, 3) images");
  const std::int64_t n = u8.size(0), pixels = u8.numel() / 3;
  Tensor out = torch::empty({n, u8.numel() / std::max<std::int64_t>(1, n)}, torch::kFloat32);
  const std::uint8_t* src = u8.data_ptr<std::uint8_t>();
  float* dst = out.data_ptr<float>();
  const bool chroma = kind == "chroma";
  at::parallel_for(0, pixels, 4096, [&](std::int64_t begin, std::int64_t end) {
    for (std::int64_t p = begin; p < end; ++p) {
      float x[3];
      for (int c = 0; c < 3; ++c) x[c] = static_cast<float>(src[3 * p + c]) / 255.0f;
      if (chroma) {
        // As chroma_features on x / 255.
        const float peak = std::max(x[0], std::max(x[1], x[2]));
        for (int c = 0; c < 3; ++c) x[c] = peak > 0.04f ? x[c] / std::max(peak, 1e-6f) : 0.0f;
      }
      for (int c = 0; c < 3; ++c) dst[3 * p + c] = x[c];
    }
  });
  if (blur_px > 0.0) {
    Tensor hwc = out.view({n, u8.size(1), u8.size(2), 3});
    gaussian_blur_hwc(hwc, blur_px);
  }
  return out;
}

Tensor central_asymmetry(const Tensor& x) {
  const Tensor xf = x.to(torch::kFloat32);
  const Tensor d = xf - xf.flip({1, 2});
  return torch::sqrt((d * d).sum({1, 2, 3}) / (xf * xf).sum({1, 2, 3}).clamp_min(1e-12));
}

Tensor rot90_images(const Tensor& x) { return x.flip({2}).transpose(1, 2).contiguous(); }

Neighbours nearest_neighbours(const Tensor& X, std::int64_t k, std::int64_t block) {
  const std::int64_t n = X.size(0);
  if (k < 1 || k >= n) {
    throw std::runtime_error("nearest_neighbours: need 1 <= k < " + std::to_string(n) + " (frames), got k = " +
                             std::to_string(k));
  }
  const Tensor Xf = X.to(torch::kFloat32).contiguous();
  const Tensor sq = (Xf * Xf).sum(1);
  Neighbours out{torch::empty({n, k}, torch::kInt64), torch::empty({n, k}, torch::kFloat32)};
  for (std::int64_t s = 0; s < n; s += block) {
    const std::int64_t e = std::min(n, s + block);
    Tensor D = sq.slice(0, s, e).unsqueeze(1) + sq.unsqueeze(0) - 2.0 * gram(Xf.slice(0, s, e), Xf);
    const Tensor rows = torch::arange(e - s, torch::kInt64);
    D.index_put_({rows, rows + s}, std::numeric_limits<float>::infinity());
    auto [dd, ii] = D.topk(k, 1, /*largest=*/false, /*sorted=*/true);
    out.index.slice(0, s, e).copy_(ii);
    out.dist2.slice(0, s, e).copy_(dd.clamp_min(0.0));
  }
  return out;
}

Tensor nearest_of(const Tensor& queries, const Tensor& X, Tensor X_sq, std::int64_t block) {
  const Tensor Xf = X.to(torch::kFloat32).contiguous();
  if (!X_sq.defined()) X_sq = (Xf * Xf).sum(1);
  const Tensor Q = queries.to(torch::kFloat32).contiguous();
  if (Q.size(1) != Xf.size(1)) {
    throw std::runtime_error("nearest_of: queries have " + std::to_string(Q.size(1)) + " features, the set " +
                             std::to_string(Xf.size(1)));
  }
  Tensor out = torch::empty({Q.size(0)}, torch::kInt64);
  for (std::int64_t s = 0; s < Q.size(0); s += block) {
    const std::int64_t e = std::min(Q.size(0), s + block);
    out.slice(0, s, e).copy_((X_sq.unsqueeze(0) - 2.0 * gram(Q.slice(0, s, e), Xf)).argmin(1));
  }
  return out;
}

Tensor affinity(const Neighbours& nbr, bool mutual) {
  const std::int64_t n = nbr.index.size(0), k = nbr.index.size(1);
  const Tensor d2 = nbr.dist2.to(torch::kFloat64);
  const Tensor scale = torch::sqrt(d2.select(1, k - 1).clamp_min(1e-12));
  const Tensor rows = torch::arange(n, torch::kInt64).repeat_interleave(k);
  const Tensor cols = nbr.index.reshape({-1});
  const Tensor w = torch::exp(-d2.reshape({-1}) / (scale.index_select(0, rows) * scale.index_select(0, cols)));
  Tensor W = torch::zeros({n, n}, torch::kFloat64);
  W.index_put_({rows, cols}, w);
  return mutual ? torch::minimum(W, W.t()) : torch::maximum(W, W.t());
}

std::pair<std::vector<std::int64_t>, std::int64_t> connected_components(const Tensor& W) {
  const std::int64_t n = W.size(0);
  const Tensor edges = (W > 0).nonzero().contiguous();  // (E, 2), rows ascending
  const std::int64_t m = edges.size(0);
  const std::int64_t* e = edges.data_ptr<std::int64_t>();
  std::vector<std::int64_t> start(static_cast<std::size_t>(n + 1), 0);
  for (std::int64_t i = 0; i < m; ++i) ++start[static_cast<std::size_t>(e[2 * i] + 1)];
  for (std::int64_t i = 0; i < n; ++i) start[static_cast<std::size_t>(i + 1)] += start[static_cast<std::size_t>(i)];
  std::vector<std::int64_t> label(static_cast<std::size_t>(n), -1);
  std::int64_t count = 0;
  std::deque<std::int64_t> queue;
  for (std::int64_t root = 0; root < n; ++root) {
    if (label[static_cast<std::size_t>(root)] >= 0) continue;
    label[static_cast<std::size_t>(root)] = count;
    queue.push_back(root);
    while (!queue.empty()) {
      const std::int64_t v = queue.front();
      queue.pop_front();
      for (std::int64_t j = start[static_cast<std::size_t>(v)]; j < start[static_cast<std::size_t>(v + 1)]; ++j) {
        const std::int64_t u = e[2 * j + 1];
        if (label[static_cast<std::size_t>(u)] < 0) {
          label[static_cast<std::size_t>(u)] = count;
          queue.push_back(u);
        }
      }
    }
    ++count;
  }
  return {label, count};
}

Eigenvectors laplacian_eigenvectors(const Tensor& W_in, std::int64_t count, bool dense) {
  const Tensor W = W_in.to(torch::kFloat64).contiguous();
  const std::int64_t n = W.size(0);
  if (count < 1 || count + 1 > n) {
    throw std::runtime_error("laplacian_eigenvectors: " + std::to_string(count + 1) + " eigenvectors of a graph of " +
                             std::to_string(n) + " frames");
  }
  const Tensor degree = W.sum(1) + 1e-9;
  const Tensor inv_sqrt = degree.rsqrt();
  Tensor top_vals, top_vecs;  // descending
  if (dense || n <= 512) {
    const Tensor S = W * inv_sqrt.unsqueeze(1) * inv_sqrt.unsqueeze(0);
    auto [vals, vecs] = torch::linalg::eigh(S, "L");  // ascending
    top_vals = vals.slice(0, n - count - 1, n).flip({0});
    top_vecs = vecs.slice(1, n - count - 1, n).flip({1});
  } else {
    // The graph is sparse (k neighbours a frame): a dense decomposition of
    // all n eigenpairs would be O(n^3).
    const Tensor edges = (W > 0).nonzero().contiguous();  // rows ascending
    const Tensor r = edges.select(1, 0), c = edges.select(1, 1);
    const Tensor v = (W.index({r, c}) * inv_sqrt.index_select(0, r) * inv_sqrt.index_select(0, c)).contiguous();
    Csr S;
    S.n = n;
    S.start.assign(static_cast<std::size_t>(n + 1), 0);
    const std::int64_t m = edges.size(0);
    const std::int64_t* e = edges.data_ptr<std::int64_t>();
    S.col.resize(static_cast<std::size_t>(m));
    S.val.assign(v.data_ptr<double>(), v.data_ptr<double>() + m);
    for (std::int64_t i = 0; i < m; ++i) {
      ++S.start[static_cast<std::size_t>(e[2 * i] + 1)];
      S.col[static_cast<std::size_t>(i)] = e[2 * i + 1];
    }
    for (std::int64_t i = 0; i < n; ++i) S.start[static_cast<std::size_t>(i + 1)] += S.start[static_cast<std::size_t>(i)];
    auto [vals, vecs] = top_eigenpairs(S, count + 1);
    top_vals = torch::from_blob(vals.data(), {count + 1}, torch::kFloat64).clone();
    const RowMatD rows = vecs;
    top_vecs = torch::from_blob(const_cast<double*>(rows.data()), {n, count + 1}, torch::kFloat64).clone();
  }
  Tensor E = top_vecs.slice(1, 1, count + 1) / degree.sqrt().unsqueeze(1);
  E = E / E.pow(2).mean(0).sqrt().unsqueeze(0);
  return {1.0 - top_vals, E.contiguous()};
}

Chart chart_from_embedding(const Tensor& E_in, int starts, int iterations, std::uint64_t seed) {
  if (starts < 1 || iterations < 1) throw std::runtime_error("chart_from_embedding: starts and iterations must be >= 1");
  const Tensor E = E_in.to(torch::kFloat64).contiguous();
  const std::int64_t K = E.size(1);
  const Tensor P = torch::linalg::pinv(E, 1e-15, /*hermitian=*/false);  // (K, N): least squares on E
  PortableNormal normal(seed);
  Chart best;
  best.residual = std::numeric_limits<double>::infinity();
  for (int s = 0; s < starts; ++s) {
    Tensor L = torch::empty({9, K}, torch::kFloat64);
    double* l = L.data_ptr<double>();
    for (std::int64_t i = 0; i < 9 * K; ++i) l[i] = normal() / std::sqrt(static_cast<double>(K));
    for (int it = 0; it < iterations; ++it) {
      const Tensor R = project_to_so3(torch::mm(E, L.t()).reshape({-1, 3, 3}));
      L = torch::mm(P, R.reshape({-1, 9})).t().contiguous();
    }
    const Tensor M = torch::mm(E, L.t()).reshape({-1, 3, 3});
    const Tensor R = project_to_so3(M);
    const double residual = (M - R).pow(2).sum({1, 2}).mean().item<double>();
    if (residual < best.residual) best = {residual, R};
  }
  return best;
}

double temporal_consistency(const Tensor& R_in, const Tensor& triplets) {
  if (triplets.numel() == 0) return -1.0;
  const Tensor R = R_in.to(torch::kFloat64);
  const Tensor a = R.index_select(0, triplets.select(1, 0)), b = R.index_select(0, triplets.select(1, 1)),
               c = R.index_select(0, triplets.select(1, 2));
  const Tensor d0 = torch::matmul(a.transpose(1, 2), b), d1 = torch::matmul(b.transpose(1, 2), c);
  const Tensor deg = angle_deg(d0, d1).contiguous();
  return median(std::vector<double>(deg.data_ptr<double>(), deg.data_ptr<double>() + deg.numel()));
}

int choose_candidate(const std::vector<ChartCandidate>& candidates) {
  // For each K the orientation the rotation test prefers (the lower left residual).
  std::vector<std::size_t> best_of_k;
  for (std::size_t i = 0; i < candidates.size(); ++i) {
    auto same = std::find_if(best_of_k.begin(), best_of_k.end(), [&](std::size_t j) { return candidates[j].K == candidates[i].K; });
    if (same == best_of_k.end()) {
      best_of_k.push_back(i);
    } else if (candidates[i].left_deg < candidates[*same].left_deg) {
      *same = i;
    }
  }
  if (best_of_k.empty()) throw std::runtime_error("choose_candidate: no candidates");
  const bool temporal = std::all_of(best_of_k.begin(), best_of_k.end(), [&](std::size_t i) { return candidates[i].temporal_deg >= 0.0; });
  if (temporal) {
    std::size_t best = best_of_k.front();
    for (std::size_t a : best_of_k) {
      const ChartCandidate &ca = candidates[a], &cb = candidates[best];
      if (ca.temporal_deg < cb.temporal_deg || (ca.temporal_deg == cb.temporal_deg && ca.left_deg < cb.left_deg)) best = a;
    }
    return static_cast<int>(best);
  }
  // Each K's rank by the rotation test and by the residual of its linear map;
  // the lowest sum of the two ranks wins, a tie going to the lower left residual.
  auto rank = [&](std::size_t a, auto key) {
    return std::count_if(best_of_k.begin(), best_of_k.end(), [&](std::size_t b) { return key(candidates[b]) < key(candidates[a]); });
  };
  auto left = [](const ChartCandidate& c) { return c.left_deg; };
  auto residual = [](const ChartCandidate& c) { return c.residual; };
  std::size_t best = best_of_k.front();
  for (std::size_t a : best_of_k) {
    const auto sum_a = rank(a, left) + rank(a, residual), sum_best = rank(best, left) + rank(best, residual);
    if (sum_a < sum_best || (sum_a == sum_best && candidates[a].left_deg < candidates[best].left_deg)) best = a;
  }
  return static_cast<int>(best);
}

std::pair<double, double> rotation_consistency(const Tensor& R_in, const Tensor& turned) {
  const Tensor R = R_in.to(torch::kFloat64);
  const Tensor Rt = R.index_select(0, turned.to(torch::kInt64));
  const Tensor G_left = project_to_so3(torch::einsum("nij,nkj->ik", {Rt, R}));
  const Tensor G_right = project_to_so3(torch::einsum("nji,njk->ik", {R, Rt}));
  auto to_vector = [](const Tensor& t) {
    const Tensor c = t.to(torch::kFloat64).contiguous();
    return std::vector<double>(c.data_ptr<double>(), c.data_ptr<double>() + c.numel());
  };
  return {median(to_vector(angle_deg(Rt, torch::matmul(G_left, R)))),
          median(to_vector(angle_deg(Rt, torch::matmul(R, G_right))))};
}

Tensor quaternion_from_matrix(const Tensor& R_in) {
  const Tensor R = R_in.to(torch::kFloat64);
  auto r = [&](int i, int j) { return R.select(-2, i).select(-1, j); };
  const Tensor w = torch::sqrt((1 + r(0, 0) + r(1, 1) + r(2, 2)).clamp_min(0)) / 2;
  Tensor x = torch::sqrt((1 + r(0, 0) - r(1, 1) - r(2, 2)).clamp_min(0)) / 2;
  Tensor y = torch::sqrt((1 - r(0, 0) + r(1, 1) - r(2, 2)).clamp_min(0)) / 2;
  Tensor z = torch::sqrt((1 - r(0, 0) - r(1, 1) + r(2, 2)).clamp_min(0)) / 2;
  x = torch::copysign(x, r(2, 1) - r(1, 2));
  y = torch::copysign(y, r(0, 2) - r(2, 0));
  z = torch::copysign(z, r(1, 0) - r(0, 1));
  const Tensor q = torch::stack({w, x, y, z}, -1);
  return q / q.norm(2, -1, /*keepdim=*/true);
}

double median(std::vector<double> values) {
  if (values.empty()) return std::numeric_limits<double>::quiet_NaN();
  const std::size_t n = values.size(), h = n / 2;
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(h), values.end());
  const double upper = values[h];
  if (n % 2 == 1) return upper;
  const double lower = *std::max_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(h));
  return 0.5 * (lower + upper);
}

}  // namespace rbd::trainer::chart

// ------------------------------------------------------------ the pipeline

namespace rbd::trainer {

namespace {

using torch::Tensor;
using namespace rbd::trainer::chart;

std::vector<Eigen::Matrix3d> to_matrices(const Tensor& R) {
  const Tensor c = R.to(torch::kFloat64).contiguous().reshape({-1, 9});
  std::vector<Eigen::Matrix3d> out(static_cast<std::size_t>(c.size(0)));
  const double* p = c.data_ptr<double>();
  for (std::size_t i = 0; i < out.size(); ++i) out[i] = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(p + 9 * i);
  return out;
}

double aligned_median_deg(const Tensor& R_chart, const std::vector<Eigen::Matrix3d>& truth) {
  return rbd::host::align_attitudes(to_matrices(R_chart), truth).median_rad * 180.0 / M_PI;
}

// uint8 (count, H, W, 3) images: frames[i] = (trajectory, frame).
Tensor gather_images(const Dataset& data, const std::vector<std::pair<std::int64_t, std::int64_t>>& frames) {
  const std::int64_t H = data.meta().height, W = data.meta().width, bytes = data.image_bytes();
  Tensor out = torch::empty({static_cast<std::int64_t>(frames.size()), H, W, 3}, torch::kUInt8);
  std::uint8_t* dst = out.data_ptr<std::uint8_t>();
  for (std::size_t i = 0; i < frames.size(); ++i) {
    std::memcpy(dst + static_cast<std::int64_t>(i) * bytes, data.image(frames[i].first, frames[i].second),
                static_cast<std::size_t>(bytes));
  }
  return out;
}

Tensor true_rotations(const Dataset& data, const std::vector<std::pair<std::int64_t, std::int64_t>>& frames) {
  Tensor out = torch::empty({static_cast<std::int64_t>(frames.size()), 3, 3}, torch::kFloat64);
  double* p = out.data_ptr<double>();
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const Eigen::Matrix3d R = rbd::host::quat_to_matrix_d(data.inertial_q_body(frames[i].first, frames[i].second));
    Eigen::Map<Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(p + 9 * i) = R;
  }
  return out;
}

std::vector<double> to_vector(const Tensor& t) {
  const Tensor c = t.to(torch::kFloat64).contiguous();
  return std::vector<double>(c.data_ptr<double>(), c.data_ptr<double>() + c.numel());
}

void check_options(const ChartOptions& o) {
  if (o.data_dir.empty()) throw std::runtime_error("no dataset directory given");
  if (o.out_dir.empty()) throw std::runtime_error("no output directory given");
  if (o.frame_stride < 1) throw std::runtime_error("frame stride must be >= 1, got " + std::to_string(o.frame_stride));
  if (o.k < 1) throw std::runtime_error("k must be >= 1, got " + std::to_string(o.k));
  if (o.features != "chroma" && o.features != "rgb") {
    throw std::runtime_error("features must be chroma or rgb, got '" + o.features + "'");
  }
  if (!(o.drop_symmetric >= 0.0)) throw std::runtime_error("drop-symmetric must be >= 0");
  if (!(o.blur >= 0.0 && o.blur <= 5.0)) throw std::runtime_error("blur must be in [0, 5] pixels");
  if (o.eigenvectors.empty()) throw std::runtime_error("no eigenvector count given");
  for (int K : o.eigenvectors) {
    if (K < 9) throw std::runtime_error("each eigenvector count must be >= 9 (the entries of a rotation), got " + std::to_string(K));
  }
  if (o.starts < 1) throw std::runtime_error("starts must be >= 1");
  if (o.iterations < 1) throw std::runtime_error("iterations must be >= 1");
  if (o.threads < 0) throw std::runtime_error("threads must be >= 0");
}

}  // namespace

ChartReport build_chart(const ChartOptions& o) {
  check_options(o);
  if (o.threads > 0) torch::set_num_threads(o.threads);
  torch::NoGradGuard no_grad;
  using Clock = std::chrono::steady_clock;
  const auto t_start = Clock::now();
  auto phase_start = t_start;
  ChartReport report;
  report.seconds = nlohmann::json::object();
  auto end_phase = [&](const char* name, const std::string& what) {
    const auto now = Clock::now();
    const double s = std::chrono::duration<double>(now - phase_start).count();
    report.seconds[name] = s;
    phase_start = now;
    if (!o.quiet) std::fprintf(stderr, "rbd-chart: %-8s %6.1f s  %s\n", name, s, what.c_str());
  };

  // -------------------------------------------------------------- frames
  const Dataset data(o.data_dir);
  const std::int64_t H = data.meta().height, Wd = data.meta().width;
  if (H != Wd) {
    throw std::runtime_error("the in-plane rotation test needs square images, got " + std::to_string(H) + " x " +
                             std::to_string(Wd));
  }
  const Split split = make_split(data.trajectories(), o.split_seed);
  const std::vector<std::int64_t>& train = split_part(split, "train");
  std::vector<std::pair<std::int64_t, std::int64_t>> sampled;
  for (std::int64_t k : train) {
    for (std::int64_t t = 0; t < data.frames(); t += o.frame_stride) sampled.emplace_back(k, t);
  }
  const Tensor images_all = gather_images(data, sampled);
  report.frames_sampled = static_cast<std::int64_t>(sampled.size());
  end_phase("load", std::to_string(sampled.size()) + " frames of " + std::to_string(train.size()) +
                        " train trajectories (every " + std::to_string(o.frame_stride) + "th frame)");

  // ------------------------------------------------ symmetric frames, features
  Tensor kept_index = torch::arange(report.frames_sampled, torch::kInt64);
  if (o.drop_symmetric > 0.0) {
    const Tensor asym = central_asymmetry(images_all.to(torch::kFloat32).div_(255.0));
    kept_index = (asym >= o.drop_symmetric).nonzero().reshape({-1});
  }
  report.frames_kept = kept_index.size(0);
  if (report.frames_kept <= o.k) {
    throw std::runtime_error(std::to_string(report.frames_kept) + " frames left after dropping the nearly centrally "
                             "symmetric ones: too few for k = " + std::to_string(o.k));
  }
  const Tensor images_kept = images_all.index_select(0, kept_index);
  const Tensor X_kept = image_features(images_kept, o.features, o.blur);
  char blur_note[48] = "";
  if (o.blur > 0.0) std::snprintf(blur_note, sizeof blur_note, ", blurred by %.2f px", o.blur);
  end_phase("features", std::to_string(report.frames_kept) + " of " + std::to_string(report.frames_sampled) +
                            " frames kept (not nearly centrally symmetric), " + o.features + " features" + blur_note);

  // -------------------------------------------------------------- graph
  const Neighbours nbr = nearest_neighbours(X_kept, o.k);
  end_phase("knn", std::to_string(o.k) + " nearest neighbours");
  Tensor W = affinity(nbr, o.mutual);
  const auto [label, components] = connected_components(W);
  report.components = components;
  std::vector<std::int64_t> size(static_cast<std::size_t>(components), 0);
  for (std::int64_t l : label) ++size[static_cast<std::size_t>(l)];
  const std::int64_t largest = std::max_element(size.begin(), size.end()) - size.begin();
  std::vector<std::int64_t> members;
  for (std::size_t i = 0; i < label.size(); ++i) {
    if (label[i] == largest) members.push_back(static_cast<std::int64_t>(i));
  }
  const Tensor component = torch::tensor(members, torch::kInt64);
  report.frames_charted = component.size(0);
  W = W.index_select(0, component).index_select(1, component);
  report.edges = (W > 0).sum().item<std::int64_t>() / 2;
  const Tensor X = X_kept.index_select(0, component).contiguous();
  const Tensor charted_in_sampled = kept_index.index_select(0, component);
  end_phase("graph", std::to_string(components) + " components; the largest has " +
                         std::to_string(report.frames_charted) + " frames, " + std::to_string(report.edges) +
                         (o.mutual ? " mutual" : "") + " edges");

  // -------------------------------------------------------------- eigenvectors
  const int count = *std::max_element(o.eigenvectors.begin(), o.eigenvectors.end());
  const Eigenvectors eig = laplacian_eigenvectors(W, count);
  W = Tensor();
  const std::vector<double> gaps = to_vector(eig.gaps);
  report.eigen_gaps.assign(gaps.begin(), gaps.begin() + std::min<std::size_t>(12, gaps.size()));
  {
    std::string g;
    char buf[32];
    for (double v : report.eigen_gaps) {
      std::snprintf(buf, sizeof buf, " %.4f", v);
      g += buf;
    }
    end_phase("eigen", std::to_string(count + 1) + " eigenvectors; 1 - lambda:" + g);
  }

  // ------------------------------------------------ the in-plane rotation test
  const Tensor X_sq = (X * X).sum(1);
  const Tensor images_charted = images_all.index_select(0, charted_in_sampled);
  const Tensor turned = nearest_of(image_features(rot90_images(images_charted), o.features, o.blur), X, X_sq);
  end_phase("turned", "nearest charted frame to each charted image turned by 90 degrees");

  // ------------------------------------------------ the temporal test's triplets
  // Consecutive sampled frames of one trajectory, all three charted.
  std::vector<std::int64_t> position(sampled.size(), -1);
  {
    const Tensor cis = charted_in_sampled.contiguous();
    for (std::int64_t i = 0; i < cis.size(0); ++i) position[static_cast<std::size_t>(cis.data_ptr<std::int64_t>()[i])] = i;
  }
  std::vector<std::int64_t> triplet_list;
  for (std::size_t i = 0; i + 2 < sampled.size(); ++i) {
    if (sampled[i].first != sampled[i + 2].first) continue;
    if (position[i] < 0 || position[i + 1] < 0 || position[i + 2] < 0) continue;
    triplet_list.insert(triplet_list.end(), {position[i], position[i + 1], position[i + 2]});
  }
  const Tensor triplets = torch::tensor(triplet_list, torch::kInt64).reshape({-1, 3});

  // -------------------------------------------------------------- candidates
  std::vector<Tensor> charts;
  for (int K : o.eigenvectors) {
    const Chart c = chart_from_embedding(eig.E.slice(1, 0, K), o.starts, o.iterations, mix_seed(o.seed, static_cast<std::uint64_t>(K)));
    for (const char* kind : {"chart", "inverse"}) {
      const Tensor R = std::string(kind) == "chart" ? c.R : c.R.transpose(1, 2).contiguous();
      const auto [left, right] = rotation_consistency(R, turned);
      const double temporal_deg = temporal_consistency(R, triplets);
      ChartCandidate cand;
      cand.K = K;
      cand.kind = kind;
      cand.residual = c.residual;
      cand.left_deg = left;
      cand.right_deg = right;
      cand.temporal_deg = temporal_deg;
      report.candidates.push_back(cand);
      charts.push_back(R);
      if (!o.quiet) {
        std::fprintf(stderr, "rbd-chart:   K %2d %-7s residual %.3f, rotation test left %.1f right %.1f deg, temporal %.1f deg\n",
                     K, kind, c.residual, left, right, temporal_deg);
      }
    }
  }
  report.chosen = chart::choose_candidate(report.candidates);
  const ChartCandidate& chosen = report.candidates[static_cast<std::size_t>(report.chosen)];
  const Tensor R_chosen = charts[static_cast<std::size_t>(report.chosen)];
  {
    char buf[128];
    std::snprintf(buf, sizeof buf, "chosen: K %d %s (left %.1f deg)", chosen.K, chosen.kind.c_str(), chosen.left_deg);
    end_phase("charts", buf);
  }

  // ------------------------------------------------ every frame of the dataset
  const std::int64_t n = data.trajectories(), F = data.frames();
  const Tensor q_chosen = quaternion_from_matrix(R_chosen);
  Tensor quat = torch::empty({n, F, 4}, torch::kFloat64);
  Tensor nearest = torch::empty({n, F}, torch::kInt64);
  const std::int64_t per_block = std::max<std::int64_t>(1, 2048 / F);
  for (std::int64_t k0 = 0; k0 < n; k0 += per_block) {
    const std::int64_t k1 = std::min(n, k0 + per_block);
    // Trajectories are contiguous in images.npy.
    const Tensor raw = torch::from_blob(const_cast<std::uint8_t*>(data.image(k0, 0)), {(k1 - k0) * F, H, Wd, 3},
                                        torch::kUInt8);
    const Tensor near = nearest_of(image_features(raw, o.features, o.blur), X, X_sq);
    nearest.slice(0, k0, k1).copy_(near.reshape({k1 - k0, F}));
    quat.slice(0, k0, k1).copy_(q_chosen.index_select(0, near).reshape({k1 - k0, F, 4}));
  }
  end_phase("extend", std::to_string(n * F) + " frames of " + std::to_string(n) + " trajectories given the chart of their nearest charted frame");

  // ------------------------------------------------ evaluation only
  nlohmann::json evaluation = nullptr;
  if (o.score) {
    std::vector<std::pair<std::int64_t, std::int64_t>> charted_frames;
    const Tensor cis = charted_in_sampled.contiguous();
    for (std::int64_t i = 0; i < cis.size(0); ++i) charted_frames.push_back(sampled[static_cast<std::size_t>(cis[i].item<std::int64_t>())]);
    const Tensor R_true = true_rotations(data, charted_frames);
    const std::vector<Eigen::Matrix3d> truth = to_matrices(R_true);
    std::tie(report.truth_left_deg, report.truth_right_deg) = rotation_consistency(R_true, turned);
    report.truth_temporal_deg = temporal_consistency(R_true, triplets);
    nlohmann::json errors = nlohmann::json::array();
    for (std::size_t c = 0; c < charts.size(); ++c) {
      report.candidates[c].error_deg = aligned_median_deg(charts[c], truth);
      errors.push_back({{"K", report.candidates[c].K}, {"kind", report.candidates[c].kind},
                        {"median_error_deg", report.candidates[c].error_deg}});
    }
    report.charted_error_deg = report.candidates[static_cast<std::size_t>(report.chosen)].error_deg;
    std::vector<std::pair<std::int64_t, std::int64_t>> val_frames;
    std::vector<std::int64_t> val_nearest;
    const Tensor near_c = nearest.contiguous();
    for (std::int64_t k : split.val) {
      for (std::int64_t t = 0; t < F; ++t) {
        val_frames.emplace_back(k, t);
        val_nearest.push_back(near_c.data_ptr<std::int64_t>()[k * F + t]);
      }
    }
    const Tensor R_val = R_chosen.index_select(0, torch::tensor(val_nearest, torch::kInt64));
    report.val_error_deg = aligned_median_deg(R_val, to_matrices(true_rotations(data, val_frames)));
    evaluation = {
        {"note", "the dataset's true attitudes (quat.npy) are read only here, to score the chart; nothing above uses them"},
        {"truth_rotation_test_deg", {{"left", report.truth_left_deg}, {"right", report.truth_right_deg}}},
        {"truth_temporal_deg", report.truth_temporal_deg},
        {"candidates", errors},
        {"chosen_charted_median_error_deg", report.charted_error_deg},
        {"val_frames", static_cast<std::int64_t>(val_frames.size())},
        {"val_median_error_deg", report.val_error_deg},
        {"alignment", "align_attitudes: chart_i ~ A truth_i C^T with fixed rotations A, C fitted per set"}};
    if (!o.quiet) {
      std::fprintf(stderr, "rbd-chart:   (evaluation) the truth: rotation test left %.1f right %.1f deg, temporal %.1f deg\n",
                   report.truth_left_deg, report.truth_right_deg, report.truth_temporal_deg);
      for (const ChartCandidate& c : report.candidates) {
        std::fprintf(stderr, "rbd-chart:   (evaluation) K %2d %-7s aligned median error %.1f deg\n", c.K, c.kind.c_str(),
                     c.error_deg);
      }
    }
    char buf[160];
    std::snprintf(buf, sizeof buf, "(evaluation) chosen chart: median error %.1f deg on the charted frames, %.1f deg on the %zu val frames",
                  report.charted_error_deg, report.val_error_deg, val_frames.size());
    end_phase("score", buf);
  }

  // -------------------------------------------------------------- outputs
  namespace fs = std::filesystem;
  fs::create_directories(o.out_dir);
  const std::string npy_path = o.out_dir + "/chart.npy";
  const std::string tmp_path = npy_path + ".tmp-" + std::to_string(::getpid());
  const Tensor qc = quat.contiguous();
  rbd::host::write_npy(tmp_path, rbd::host::NpyDtype::kFloat64, {n, F, 4}, qc.data_ptr<double>(),
                       static_cast<std::size_t>(qc.numel()) * sizeof(double));
  std::error_code ec;
  fs::rename(tmp_path, npy_path, ec);
  if (ec) {
    fs::remove(tmp_path);
    throw std::runtime_error(npy_path + ": cannot rename into place: " + ec.message());
  }
  report.seconds["total"] = std::chrono::duration<double>(Clock::now() - t_start).count();

  nlohmann::json candidates = nlohmann::json::array();
  for (const ChartCandidate& c : report.candidates) {
    candidates.push_back({{"K", c.K}, {"kind", c.kind}, {"residual", c.residual}, {"left_deg", c.left_deg}, {"right_deg", c.right_deg},
                          {"temporal_deg", c.temporal_deg}});
  }
  nlohmann::json& j = report.json;
  j = {{"format", "rbd-chart"},
       {"version", 1},
       {"dataset", fs::absolute(o.data_dir).lexically_normal().string()},
       {"options",
        {{"split_seed", o.split_seed},
         {"frame_stride", o.frame_stride},
         {"k", o.k},
         {"features", o.features},
         {"blur", o.blur},
         {"mutual", o.mutual},
         {"drop_symmetric", o.drop_symmetric},
         {"eigenvectors", o.eigenvectors},
         {"starts", o.starts},
         {"iterations", o.iterations},
         {"seed", o.seed},
         {"threads", o.threads},
         {"score", o.score}}},
       {"split", {{"seed", o.split_seed}, {"train", split.train.size()}, {"val", split.val.size()}, {"test", split.test.size()}}},
       {"frames", {{"sampled", report.frames_sampled}, {"kept", report.frames_kept}, {"charted", report.frames_charted}}},
       {"graph", {{"components", report.components}, {"edges", report.edges}, {"mutual", o.mutual}}},
       {"eigen_gaps", report.eigen_gaps},
       {"candidates", candidates},
       {"chosen",
        {{"index", report.chosen}, {"K", chosen.K}, {"kind", chosen.kind}, {"residual", chosen.residual},
         {"left_deg", chosen.left_deg}, {"right_deg", chosen.right_deg}}},
       {"output",
        {{"file", "chart.npy"},
         {"dtype", "float64"},
         {"shape", {n, F, 4}},
         {"quaternion", "[w, x, y, z], w >= 0; an attitude up to fixed rotations on either side (and possibly its inverse)"},
         {"frames", "every frame of every trajectory: the chart of its nearest charted frame in feature space"}}},
       {"evaluation_only", evaluation},
       {"seconds", report.seconds}};
  rbd::host::write_file_atomic(o.out_dir + "/chart.json", j.dump(2) + "\n");
  if (!o.quiet) {
    std::fprintf(stderr, "rbd-chart: wrote %s and chart.json (%.1f s in all)\n", npy_path.c_str(),
                 report.seconds["total"].get<double>());
  }
  return report;
}

}  // namespace rbd::trainer
