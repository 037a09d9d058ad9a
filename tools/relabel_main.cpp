// rbd-relabel: a chart from a learned model's own trajectories. Every frame
// of a dataset is encoded by the flight runtime, a torque-free trajectory
// under the model's J is fitted to windows of consecutive encoded frames
// (fit_state, rbd/state_fit.h), and each frame takes the attitude of the
// fitted trajectory whose window is centred nearest to it. The result is
// written as rbd-chart writes its chart (chart.npy: float64 (n, T, 4),
// [w, x, y, z], w >= 0), so that `rbd-train --chart` trains an encoder
// against it (experiments.md, E76).
//
// Why: an encoder's errors are correlated from frame to frame and across a
// trajectory (a warped chart, E66c). A physical trajectory under a good J
// cannot follow a warp over a long window, so the fitted attitudes may be
// nearer the truth than the encodings they were fitted to. No ground truth
// is read unless --score asks for it, and then only to report.
#include <CLI/CLI.hpp>
#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "alignment.h"
#include "atomic_output.h"
#include "model_file.h"
#include "npy.h"
#include "progress.h"
#include "rbd/predictor.h"
#include "rbd/state_fit.h"
#include "relabel.h"

namespace {

constexpr double kRadToDeg = 57.29577951308232;

Eigen::Matrix3d to_eigen(const rbd::Mat3& R) {
  Eigen::Matrix3d out;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) out(r, c) = static_cast<double>(R.m[r][c]);
  return out;
}

void fail_on(rbd::Status st, const char* what) {
  if (!rbd::ok(st)) throw std::runtime_error(std::string(what) + " returned " + rbd::status_name(st));
}

struct TrajectoryResult {
  std::vector<Eigen::Matrix3d> encoded, fitted;  // per frame
  std::uint32_t failed_fits = 0;                 // windows whose frames keep their encodings
};

struct Relabeler {
  const rbd::Model* model;
  const std::uint8_t* images;
  std::size_t image_bytes;
  std::uint32_t frames, window, hop;

  TrajectoryResult run(rbd::Predictor& predictor, std::int64_t k) const {
    TrajectoryResult r;
    std::vector<rbd::Mat3> encoded(frames);
    for (std::uint32_t t = 0; t < frames; ++t) {
      fail_on(predictor.encode(images + (k * frames + t) * static_cast<std::int64_t>(image_bytes), image_bytes,
                               &encoded[t]),
              "encode");
      r.encoded.push_back(to_eigen(encoded[t]));
    }
    std::vector<rbd::Mat3> fitted(frames);
    r.failed_fits = rbd::tools::fit_trajectory_attitudes(encoded.data(), frames, window, hop, model->inertia,
                                                         model->integrator, fitted.data());
    for (const rbd::Mat3& R : fitted) r.fitted.push_back(to_eigen(R));
    return r;
  }
};

nlohmann::json error_summary(const std::vector<Eigen::Matrix3d>& latent, const std::vector<Eigen::Matrix3d>& truth) {
  const rbd::host::AttitudeAlignment a = rbd::host::align_attitudes(latent, truth);
  return {{"median_deg", a.median_rad * kRadToDeg}, {"mean_deg", a.mean_rad * kRadToDeg}};
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "A chart from a learned model's own trajectories: encode every frame of a dataset in the flight\n"
      "runtime, fit a torque-free trajectory under the model's J to each window of --window consecutive\n"
      "frames (windows --hop frames apart), and give each frame the fitted attitude of the window centred\n"
      "nearest to it. Writes OUT/chart.npy (float64 (n, T, 4) quaternions [w, x, y, z], as rbd-chart) for\n"
      "rbd-train --chart, and OUT/chart.json. With --score, reports the aligned error of the encodings\n"
      "and of the fitted attitudes against the dataset's true attitudes (evaluation only: the chart\n"
      "does not depend on them)."};
  std::string model_path, dataset, out_dir;
  std::uint32_t window = 0, hop = 8;
  unsigned threads = 1;
  bool score = false;
  app.add_option("--model", model_path, "model file (.rbdm); float32 gives the finest encodings")->required();
  app.add_option("--dataset", dataset, "dataset directory (images.npy; quat.npy for --score)")->required();
  app.add_option("--out", out_dir, "output directory (created)")->required();
  app.add_option("--window", window, "frames per fitted window (0: the whole trajectory)")
      ->check(CLI::Range(0u, rbd::kMaxFitFrames))
      ->capture_default_str();
  app.add_option("--hop", hop, "frames between the starts of consecutive windows")
      ->check(CLI::Range(1u, rbd::kMaxFitFrames))
      ->capture_default_str();
  app.add_option("--threads", threads, "worker threads (the chart does not depend on them)")
      ->check(CLI::Range(1u, 64u))
      ->capture_default_str();
  app.add_flag("--score", score, "report the errors against the true attitudes (quat.npy)");
  CLI11_PARSE(app, argc, argv);
  try {
    const rbd::tools::ModelFile f(model_path);
    if (f.status != rbd::Status::kOk) {
      std::fprintf(stderr, "rbd-relabel: %s: invalid model: %s\n", model_path.c_str(), f.describe_failure().c_str());
      return 1;
    }
    const rbd::Model& m = f.model;
    const std::size_t image_bytes = static_cast<std::size_t>(m.image_height) * m.image_width * m.image_channels;
    const rbd::host::NpyFile images(dataset + "/images.npy");
    images.require_shape({-1, -1, m.image_height, m.image_width, m.image_channels});
    const std::int64_t n = images.shape()[0];
    const std::uint32_t frames = static_cast<std::uint32_t>(images.shape()[1]);
    if (window == 0) {
      if (frames > rbd::kMaxFitFrames) {
        throw std::runtime_error(dataset + ": trajectories have " + std::to_string(frames) + " frames, more than a fit takes (" +
                                 std::to_string(rbd::kMaxFitFrames) + "): give --window");
      }
      window = frames;
    }
    if (window < 3) throw std::runtime_error("--window must be 0 or at least 3");
    if (frames < window) {
      throw std::runtime_error(dataset + ": trajectories have " + std::to_string(frames) + " frames, fewer than --window " +
                               std::to_string(window));
    }
    const Relabeler relabeler{&m, images.as_uint8(), image_bytes, frames, window, hop};
    std::vector<TrajectoryResult> results(static_cast<std::size_t>(n));
    rbd::host::ProgressBar progress("relabel", n);
    std::atomic<std::int64_t> done{0};
    std::vector<std::thread> workers;
    std::vector<std::string> errors(threads);
    for (unsigned w = 0; w < threads; ++w) {
      workers.emplace_back([&, w] {
        try {
          std::vector<std::uint32_t> arena(rbd::required_arena_bytes(m) / 4 + 1);
          rbd::Predictor predictor;
          fail_on(predictor.init(m, arena.data(), arena.size() * 4), "init");
          for (std::int64_t k = w; k < n; k += threads) {
            results[static_cast<std::size_t>(k)] = relabeler.run(predictor, k);
            const std::int64_t finished = ++done;
            if (w == 0) progress.update(finished);
          }
        } catch (const std::exception& e) {
          errors[w] = e.what();
        }
      });
    }
    for (auto& t : workers) t.join();
    progress.update(done);
    progress.finish();
    for (const auto& e : errors) {
      if (!e.empty()) throw std::runtime_error(e);
    }

    std::vector<double> quats(static_cast<std::size_t>(n) * frames * 4);
    std::uint64_t failed_fits = 0;
    std::vector<Eigen::Matrix3d> encoded, fitted;
    for (std::int64_t k = 0; k < n; ++k) {
      const TrajectoryResult& r = results[static_cast<std::size_t>(k)];
      failed_fits += r.failed_fits;
      for (std::uint32_t t = 0; t < frames; ++t) {
        Eigen::Quaterniond q(r.fitted[t]);
        q.normalize();
        if (q.w() < 0) q.coeffs() *= -1.0;
        double* dst = quats.data() + (static_cast<std::size_t>(k) * frames + t) * 4;
        dst[0] = q.w(), dst[1] = q.x(), dst[2] = q.y(), dst[3] = q.z();
      }
      encoded.insert(encoded.end(), r.encoded.begin(), r.encoded.end());
      fitted.insert(fitted.end(), r.fitted.begin(), r.fitted.end());
    }
    std::filesystem::create_directories(out_dir);
    const std::string tmp = out_dir + "/chart.npy.tmp";
    rbd::host::write_npy(tmp, rbd::host::NpyDtype::kFloat64, {n, static_cast<std::int64_t>(frames), 4}, quats.data(),
                         quats.size() * sizeof(double));
    std::filesystem::rename(tmp, out_dir + "/chart.npy");
    nlohmann::json report = {{"format", "rbd-relabel"},
                             {"model", std::filesystem::absolute(model_path).lexically_normal().string()},
                             {"dataset", std::filesystem::absolute(dataset).lexically_normal().string()},
                             {"options", {{"window", window}, {"hop", hop}}},
                             {"trajectories", n},
                             {"frames", frames},
                             {"failed_fits", failed_fits}};
    std::printf("rbd-relabel: %lld trajectories x %u frames, windows of %u frames every %u, %llu fits failed\n",
                static_cast<long long>(n), frames, window, hop, static_cast<unsigned long long>(failed_fits));
    if (score) {
      const rbd::host::NpyFile truth_q(dataset + "/quat.npy");
      truth_q.require_shape({n, frames, 4});
      std::vector<Eigen::Matrix3d> truth;
      for (std::int64_t i = 0; i < n * frames; ++i) truth.push_back(rbd::host::quat_to_matrix_d(truth_q.as_float64() + i * 4));
      report["score"] = {{"encoded", error_summary(encoded, truth)}, {"fitted", error_summary(fitted, truth)}};
      std::printf("  aligned error, encoded: median %.2f deg, mean %.2f deg\n",
                  report["score"]["encoded"]["median_deg"].get<double>(), report["score"]["encoded"]["mean_deg"].get<double>());
      std::printf("  aligned error, fitted:  median %.2f deg, mean %.2f deg\n",
                  report["score"]["fitted"]["median_deg"].get<double>(), report["score"]["fitted"]["mean_deg"].get<double>());
    }
    rbd::host::write_file_atomic(out_dir + "/chart.json", report.dump(2) + "\n");
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-relabel: %s\n", e.what());
    return 1;
  }
}
