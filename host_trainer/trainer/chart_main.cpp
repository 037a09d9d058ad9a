// rbd-chart: a pseudo-attitude for every frame of a dataset from the images
// alone (chart.h; experiment E53, scripts/spectral-chart.py).
#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>

#include "chart.h"
#include "memory.h"

int main(int argc, char** argv) {
  rbd::host::retain_freed_memory(argv);  // memory.h: large tensors are reused, not faulted in again
  rbd::trainer::ChartOptions o;
  bool no_mutual = false;
  CLI::App app{
      "A chart of SO(3) from the images alone (experiment E53): every frame-stride-th frame of the\n"
      "split's train trajectories, less the nearly centrally symmetric ones, is a node of a k-nearest-\n"
      "neighbour graph; a 9 x K linear map of its first Laplacian eigenvectors, found by alternating\n"
      "projections onto SO(3), gives each frame a rotation. Each candidate (K, the chart or its inverse)\n"
      "is scored without labels by the in-plane rotation test (the nearest frame to an image turned by\n"
      "90 degrees must be one fixed left multiplication away); the best is extended to every frame of\n"
      "the dataset (the chart of its nearest charted frame) and written to <out>/chart.npy (float64,\n"
      "(n, T+1, 4), [w, x, y, z], w >= 0), with a report <out>/chart.json.\n"
      "The ground truth (quat.npy) is not used, except with --score, which is evaluation only."};
  app.add_option("--data", o.data_dir, "dataset directory")->required();
  app.add_option("--out", o.out_dir, "output directory (created)")->required();
  app.add_option("--seed", o.split_seed, "split seed (make_split, as rbd-train --seed): its train trajectories are charted")
      ->capture_default_str();
  app.add_option("--frame-stride", o.frame_stride, "every S-th frame of each train trajectory")
      ->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--k", o.k, "neighbours per frame")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--features", o.features, "chroma (each lit pixel over its brightest channel) | rgb")
      ->check(CLI::IsMember({"chroma", "rgb"}))->capture_default_str();
  app.add_option("--blur", o.blur, "Gaussian blur of the features, standard deviation in pixels (0: none)")
      ->check(CLI::Range(0.0, 5.0))->capture_default_str();
  app.add_flag("--no-mutual", no_mutual, "keep an edge if either frame is among the other's k (default: both)");
  app.add_option("--drop-symmetric", o.drop_symmetric, "leave out frames with |x - rot180 x| / |x| below T (0: none)")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_option("--eigenvectors", o.eigenvectors, "the numbers K of Laplacian eigenvectors tried (each >= 9)")
      ->check(CLI::Range(9, 1000))->capture_default_str();
  app.add_option("--starts", o.starts, "random starts of the alternating projections per K")
      ->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--iterations", o.iterations, "alternating projections per start")
      ->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--chart-seed", o.seed, "seed of the random starts")->capture_default_str();
  app.add_option("--threads", o.threads, "CPU threads for LibTorch (0: its default)")
      ->check(CLI::NonNegativeNumber)->capture_default_str();
  app.add_flag("--score", o.score,
               "evaluation only: read the true attitudes and report the aligned median error of the charts "
               "(on the charted frames and on every frame of the val split); the chart itself never uses them");
  app.add_flag("--quiet", o.quiet, "no progress lines on stderr");
  CLI11_PARSE(app, argc, argv);
  o.mutual = !no_mutual;
  try {
    const rbd::trainer::ChartReport r = rbd::trainer::build_chart(o);
    const rbd::trainer::ChartCandidate& c = r.candidates[static_cast<std::size_t>(r.chosen)];
    std::printf("chart: %lld of %lld frames charted; chosen K %d %s (rotation test left %.1f deg, right %.1f deg)\n",
                static_cast<long long>(r.frames_charted), static_cast<long long>(r.frames_sampled), c.K, c.kind.c_str(),
                c.left_deg, c.right_deg);
    if (o.score) {
      std::printf("evaluation only: aligned median attitude error %.1f deg on the charted frames, %.1f deg on the val frames\n",
                  r.charted_error_deg, r.val_error_deg);
    }
    std::printf("wrote %s/chart.npy and chart.json\n", o.out_dir.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-chart: %s\n", e.what());
    return 1;
  }
  return 0;
}
