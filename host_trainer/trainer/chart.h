// A chart of SO(3) from the images alone (experiment E53, docs/experiments.md;
// the C++ version of scripts/spectral-chart.py): a pseudo-attitude for every
// frame of a dataset, found without ground truth.
//
// Every frame_stride-th frame of the split's train trajectories, less the
// nearly centrally symmetric ones, is a node of a mutual k-nearest-neighbour
// graph in feature space; the first non-trivial eigenvectors of its
// normalised Laplacian are, on a faithful graph, a linear image of the nine
// entries of the attitude, and a 9 x K linear map found by alternating
// projections onto SO(3) gives each frame a rotation. The candidates (K, the
// chart or its inverse) are scored without labels by the in-plane rotation
// (the nearest frame to a frame's image turned by 90 degrees must be a left
// multiplication of its attitude by one fixed rotation), by the temporal test
// (along a trajectory the rotation from one charted frame to the next changes
// slowly: the body rate varies on the time scale of the dynamics) and by the
// linear map's residual; chart::choose_candidate keeps one. The chosen chart is
// extended to every frame of the dataset (the chart of the nearest charted
// frame) and written as <out>/chart.npy (float64, (n, T+1, 4), [w, x, y, z],
// w >= 0) with a report <out>/chart.json.
//
// The ground truth is read only with `score` (evaluation).
//
// Host-side code: errors are std::runtime_error with the reason.
#pragma once

#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>
#include <vector>

namespace rbd::trainer {

struct ChartOptions {
  std::string data_dir;
  std::string out_dir;               // created; chart.npy and chart.json are written there
  std::uint64_t split_seed = 0;      // make_split(n, split_seed): its train trajectories are charted
  int frame_stride = 10;             // every frame_stride-th frame of each train trajectory
  int k = 10;                        // neighbours per frame
  std::string features = "chroma";   // chroma | rgb
  double blur = 0.0;                 // Gaussian blur of the features, standard deviation in pixels (0: none)
  bool mutual = true;                // an edge only if each frame is among the other's k
  double drop_symmetric = 0.5;       // leave out frames with |x - rot180 x| / |x| below this (0: none)
  std::vector<int> eigenvectors = {9, 10, 11, 12, 14, 16};  // the K tried
  int starts = 10;                   // random starts of the alternating projections, per K
  int iterations = 60;               // alternating projections per start
  std::uint64_t seed = 0;            // of the random starts
  int threads = 0;                   // LibTorch CPU threads (0: its default)
  bool score = false;                // evaluation only: compare with the dataset's true attitudes
  bool quiet = false;                // no progress lines on stderr
};

struct ChartCandidate {
  int K = 0;
  std::string kind;         // chart | inverse
  double residual = 0.0;    // mean ||M_i - R_i||_F^2 of the fitted linear map
  double left_deg = 0.0;    // median residual of R[turned] ~ G R (the label-free score)
  double right_deg = 0.0;   // median residual of R[turned] ~ R G
  double temporal_deg = -1.0;  // median change of the step along the trajectories (label-free); -1: no triplets
  double error_deg = -1.0;  // score only: aligned median attitude error on the charted frames
};

struct ChartReport {
  std::int64_t frames_sampled = 0;    // every frame_stride-th frame of the train trajectories
  std::int64_t frames_kept = 0;       // of those, not nearly centrally symmetric
  std::int64_t frames_charted = 0;    // of those, in the graph's largest connected component
  std::int64_t edges = 0;             // undirected edges of the graph
  std::int64_t components = 0;
  std::vector<double> eigen_gaps;     // 1 - lambda of the normalised affinity, the first 12 (0 is the constant)
  std::vector<ChartCandidate> candidates;
  int chosen = -1;                    // index into candidates
  double truth_left_deg = -1.0, truth_right_deg = -1.0;  // score only: the rotation test on the true attitudes
  double truth_temporal_deg = -1.0;   // score only: the temporal test on the true attitudes
  double charted_error_deg = -1.0;    // score only: aligned median error of the chosen chart, charted frames
  double val_error_deg = -1.0;        // score only: the same on every frame of the val trajectories
  nlohmann::json seconds;             // per phase, and "total"
  nlohmann::json json;                // what chart.json holds
};

// Runs the whole pipeline and writes <out_dir>/chart.npy and chart.json.
ChartReport build_chart(const ChartOptions& options);

}  // namespace rbd::trainer
