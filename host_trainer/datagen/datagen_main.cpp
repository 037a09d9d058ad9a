// rbd-datagen: simulate and render a dataset of a freely rotating body.
#include <CLI/CLI.hpp>
#include <Eigen/Eigenvalues>
#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <string>
#include <thread>

#include "bodies.h"
#include "generate.h"
#include "progress.h"

namespace {

void print_bodies() {
  std::printf("%-18s %-36s %s\n", "body", "principal moments (normalised)", "J (body frame)");
  for (const std::string& name : rbd::datagen::body_names()) {
    const rbd::datagen::Body b = rbd::datagen::make_body(name);
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(b.J);
    const Eigen::Vector3d m = eig.eigenvalues();
    std::printf("%-18s %.4f %.4f %.4f (%.3f %.3f 1)  ", name.c_str(), m[0], m[1], m[2], m[0] / m[2], m[1] / m[2]);
    for (int r = 0; r < 3; ++r) {
      std::printf("[%7.4f %7.4f %7.4f]", b.J(r, 0), b.J(r, 1), b.J(r, 2));
    }
    std::printf("\n%-18s %s\n%-18s J: %s\n", "", b.description.c_str(), "", b.J_source.c_str());
  }
}

// Staging directories of runs that were killed before they finished.
void warn_about_stale_staging(const std::string& out) {
  namespace fs = std::filesystem;
  const fs::path target(out);
  const fs::path parent = target.parent_path().empty() ? fs::path(".") : target.parent_path();
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(parent, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(target.filename().string() + ".partial-", 0) == 0) {
      std::fprintf(stderr, "rbd-datagen: note: %s is left from an interrupted run; it is incomplete, delete it\n",
                   entry.path().c_str());
    }
  }
}

int generate_one(rbd::datagen::DatasetConfig config, const std::string& out, bool force) {
  rbd::datagen::validate(config);
  warn_about_stale_staging(out);
  const auto start = std::chrono::steady_clock::now();
  rbd::host::ProgressBar bar("datagen " + config.body, config.n);
  const rbd::datagen::Dataset d = rbd::datagen::generate(config, [&](int done) { bar.update(done); });
  bar.finish();
  rbd::datagen::write_dataset(d, out, force);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::fflush(stdout);
  std::printf("wrote %s: %d trajectories x %d frames of %dx%d, seed %llu, %.1f s\n", out.c_str(), config.n,
              config.steps + 1, config.image_size, config.image_size, static_cast<unsigned long long>(config.seed),
              seconds);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Simulate (double-precision RK4) and render (28x28 RGB) a dataset of a freely rotating rigid body.\n"
      "Writes OUT/meta.json, images.npy, quat.npy, pi.npy, omega.npy and preview.png (docs/datasets.md).\n"
      "Example: rbd-datagen --body prism --out data/prism     all six: rbd-datagen --body all --out data"};
  rbd::datagen::DatasetConfig config;
  std::string out;
  bool force = false;
  bool list = false;
  app.add_flag("--list", list, "print the bodies with their J and principal moments, then exit");
  app.add_option("--body", config.body, "cube, prism, cube-nonuniform, prism-nonuniform, calipso, cloudsat, or all");
  app.add_option("--n", config.n, "number of trajectories")->capture_default_str();
  app.add_option("--steps", config.steps, "time steps T per trajectory (T+1 frames are stored)")->capture_default_str();
  app.add_option("--dt", config.dt, "seconds between frames")->capture_default_str();
  app.add_option("--seed", config.seed, "random seed of the initial conditions")->capture_default_str();
  app.add_option("--out", out, "output directory (default data/BODY; with --body all, the parent directory)");
  app.add_option("--image-size", config.image_size, "image height = width in pixels")->capture_default_str();
  app.add_option("--supersample", config.supersample, "rasterise at this many times the size, then area-average")
      ->capture_default_str();
  app.add_option("--substeps", config.substeps, "ground-truth RK4 steps per frame")->capture_default_str();
  app.add_option("--pi-norm", config.pi_norm, "|Pi_0|, the norm of the initial body angular momentum")
      ->capture_default_str();
  config.threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  app.add_option("--threads", config.threads, "worker threads (the output does not depend on it)")
      ->capture_default_str();
  app.add_flag("--force", force, "replace an existing output directory");
  CLI11_PARSE(app, argc, argv);

  try {
    if (list) {
      print_bodies();
      return 0;
    }
    if (config.body.empty()) {
      std::fprintf(stderr, "rbd-datagen: --body is required (or --list); see --help\n");
      return 2;
    }
    if (config.body == "all") {
      const std::string root = out.empty() ? std::string("data") : out;
      for (const std::string& name : rbd::datagen::body_names()) {
        config.body = name;
        generate_one(config, root + "/" + name, force);
      }
      return 0;
    }
    return generate_one(config, out.empty() ? "data/" + config.body : out, force);
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "rbd-datagen: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-datagen: %s\n", e.what());
    return 1;
  }
}
