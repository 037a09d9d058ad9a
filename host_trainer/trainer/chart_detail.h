// The steps of build_chart (chart.h), on LibTorch CPU tensors, for the tests.
// Rotations are (..., 3, 3) float64 tensors; images (N, H, W, 3) float32 in
// [0, 1]; feature rows (N, D) float32.
#pragma once

#include <torch/torch.h>

#include "chart.h"

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

namespace rbd::trainer::chart {

// The nearest rotation (Frobenius norm) to each 3 x 3 matrix: U V^T from the
// SVD, with U's last column negated where det(U V^T) < 0. (..., 3, 3) float64.
torch::Tensor project_to_so3(const torch::Tensor& M);

// Angle in degrees between each pair of rotations (N, 3, 3) -> (N).
torch::Tensor angle_deg(const torch::Tensor& Ra, const torch::Tensor& Rb);

// Each pixel divided by its brightest channel where that is above 0.04,
// black elsewhere (the dim faces count as much as the lit ones). Same shape.
torch::Tensor chroma_features(const torch::Tensor& x);

// uint8 (N, H, W, 3) images to (N, H W 3) float32 feature rows: x / 255
// ("rgb") or chroma_features of it ("chroma"), computed pixel by pixel, then,
// where blur_px > 0, each channel blurred by a normalised Gaussian of that
// standard deviation in pixels (radius ceil(3 sigma), zero outside the
// image; the same order of sums on every thread count).
torch::Tensor image_features(const torch::Tensor& images_u8, const std::string& kind, double blur_px = 0.0);

// The Gaussian blur of image_features, in place on float32 (N, H, W, C).
void gaussian_blur_hwc(torch::Tensor& x, double sigma_px);

// |x - rot180 x| / |x| per image, rot180 flipping both H and W: 0 for a
// centrally symmetric image. (N, H, W, 3) -> (N) float32.
torch::Tensor central_asymmetry(const torch::Tensor& x);

// numpy.rot90(x, 1, axes=(1, 2)) of (N, H, W, C): out[n][r][c] = x[n][c][W-1-r].
torch::Tensor rot90_images(const torch::Tensor& x);

struct Neighbours {
  torch::Tensor index;  // (N, k) int64, nearest first, never the row itself
  torch::Tensor dist2;  // (N, k) float32, squared Euclidean distances (>= 0)
};

// The k nearest other rows of X by squared Euclidean distance (brute force
// in blocks of `block` rows).
Neighbours nearest_neighbours(const torch::Tensor& X, std::int64_t k, std::int64_t block = 1024);

// (Both use Eigen's matrix product for the inner products.)
// Index of the nearest row of X for each row of `queries`; `X_sq` is
// (X * X).sum(1) (computed when undefined).
torch::Tensor nearest_of(const torch::Tensor& queries, const torch::Tensor& X, torch::Tensor X_sq = {},
                         std::int64_t block = 1024);

// Self-tuning Gaussian weights exp(-d2_ij / (s_i s_j)), s_i the distance to
// the k-th neighbour, as a dense symmetric (N, N) float64 matrix: min(W, W^T)
// when mutual (an edge only if both directions exist), else max.
torch::Tensor affinity(const Neighbours& nbr, bool mutual);

// Component label of each node of the graph of W's nonzero pattern (BFS),
// and the number of components.
std::pair<std::vector<std::int64_t>, std::int64_t> connected_components(const torch::Tensor& W);

struct Eigenvectors {
  torch::Tensor gaps;  // (count + 1) float64: 1 - lambda, descending lambda (the first is the constant's)
  torch::Tensor E;     // (N, count) float64: eigenvectors 1..count over sqrt(degree), unit RMS columns
};

// The largest count + 1 eigenpairs of D^-1/2 W D^-1/2, less the first: a
// dense decomposition (torch::linalg::eigh) for small graphs or when `dense`,
// else Chebyshev-filtered subspace iteration on the sparse graph.
Eigenvectors laplacian_eigenvectors(const torch::Tensor& W, std::int64_t count, bool dense = false);

struct Chart {
  double residual = 0.0;  // mean ||M_i - R_i||_F^2
  torch::Tensor R;        // (N, 3, 3) float64
};

// L (9 x K) so that reshape(L e_i) is as close to a rotation as can be, by
// alternating projections (R_i = project(L e_i); L = least squares of vec R
// on E) from `starts` random L (seeded: the same result for the same seed);
// the start of least residual.
Chart chart_from_embedding(const torch::Tensor& E, int starts, int iterations, std::uint64_t seed);

// The candidate kept (an index into candidates): for each K the orientation
// with the lower left residual of the rotation test; of those, the lowest
// temporal residual where every candidate has one (a tie goes to the lower
// left residual), else the lowest sum of the ranks by left residual and by
// the linear map's residual. All three scores are label-free: the rotation
// test checks that the chart turns with the image, the temporal test that it
// moves smoothly along the trajectories, the residual that the eigenvectors
// are a linear image of rotation matrices.
int choose_candidate(const std::vector<ChartCandidate>& candidates);

// The temporal test: for triplets (M, 3) of charted frames a, b, c, each the
// next sampled frame of the same trajectory after the one before, the median
// in degrees of the angle between the steps D0 = R_a^T R_b and D1 = R_b^T R_c.
// A body turning at a constant body rate scores 0; torque-free motion, whose
// body rate changes slowly, little; a chart folded across attitudes jumps.
// The angle between D0 and D1 is that of D1 D0^T too, so the chart and its
// inverse (R -> R^T) score the same: the test measures K, the rotation test
// the orientation. -1 without triplets.
double temporal_consistency(const torch::Tensor& R, const torch::Tensor& triplets);

// Median residual in degrees of R[turned] ~ G R with one fitted rotation G
// (left), and of R[turned] ~ R G (right).
std::pair<double, double> rotation_consistency(const torch::Tensor& R, const torch::Tensor& turned);

// (N, 3, 3) float64 rotations to (N, 4) [w, x, y, z], w >= 0.
torch::Tensor quaternion_from_matrix(const torch::Tensor& R);

// Median of the values (the mean of the two middle ones for an even count).
double median(std::vector<double> values);

}  // namespace rbd::trainer::chart
