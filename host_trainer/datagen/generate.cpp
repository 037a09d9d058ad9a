#include "generate.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <thread>

#include "atomic_output.h"
#include "npy.h"
#include "portable_random.h"
#include "simulate.h"

namespace rbd::datagen {
namespace {

using nlohmann::json;

json matrix_json(const Eigen::Matrix3d& m) {
  json rows = json::array();
  for (int r = 0; r < 3; ++r) {
    rows.push_back({m(r, 0), m(r, 1), m(r, 2)});
  }
  return rows;
}

}  // namespace

void validate(const DatasetConfig& c) {
  make_body(c.body);  // throws for an unknown name
  auto require = [](bool ok, const std::string& what) {
    if (!ok) {
      throw std::invalid_argument(what);
    }
  };
  require(c.n >= 1 && c.n <= 1000000, "--n must be in [1, 1000000]");
  require(c.steps >= 1 && c.steps <= 100000, "--steps must be in [1, 100000]");
  require(std::isfinite(c.dt) && c.dt > 0.0 && c.dt <= 1.0, "--dt must be in (0, 1] seconds");
  require(c.image_size >= 8 && c.image_size <= 1024, "--image-size must be in [8, 1024]");
  require(c.supersample >= 1 && c.supersample <= 16, "--supersample must be in [1, 16]");
  require(c.substeps >= 1 && c.substeps <= 100000, "--substeps must be in [1, 100000]");
  require(std::isfinite(c.pi_norm) && c.pi_norm > 0.0, "--pi-norm must be positive");
  require(c.threads >= 1 && c.threads <= 256, "--threads must be in [1, 256]");
  const double bytes = static_cast<double>(c.n) * (c.steps + 1) * c.image_size * c.image_size * 3.0;
  require(bytes < 16e9, "the image array would exceed 16 GB: lower --n, --steps or --image-size");
}

Dataset generate(const DatasetConfig& config, const std::function<void(int)>& on_progress) {
  validate(config);
  Dataset d;
  d.config = config;
  d.body = make_body(config.body);
  d.camera = default_camera(d.body.mesh.bounding_radius());
  const std::size_t n = static_cast<std::size_t>(config.n);
  const std::size_t frames = static_cast<std::size_t>(config.steps) + 1;
  const std::size_t image_bytes = static_cast<std::size_t>(config.image_size) * config.image_size * 3;
  d.images.resize(n * frames * image_bytes);
  d.quat.resize(n * frames * 4);
  d.pi.resize(n * frames * 3);
  d.omega.resize(n * frames * 3);

  // Initial conditions, in trajectory order: R0 uniform on SO(3), Pi0
  // uniform on the sphere of radius pi_norm.
  PortableRandom rng(config.seed);
  std::vector<Eigen::Quaterniond> q0(n);
  std::vector<Eigen::Vector3d> pi0(n);
  for (std::size_t i = 0; i < n; ++i) {
    q0[i] = rng.rotation();
    pi0[i] = config.pi_norm * rng.unit_vector();
  }

  std::atomic<int> done{0};
  std::atomic<bool> failed{false};
  std::string failure;
  auto work = [&](std::size_t begin, std::size_t end) {
    try {
      Renderer renderer(d.body.mesh, d.camera, config.image_size, config.supersample);
      for (std::size_t i = begin; i < end && !failed; ++i) {
        const std::vector<TrueState> traj = simulate(q0[i], pi0[i], d.body.J, config.dt, config.steps, config.substeps);
        for (std::size_t t = 0; t < frames; ++t) {
          const TrueState& s = traj[t];
          const std::size_t k = i * frames + t;
          d.quat[4 * k + 0] = s.inertial_q_body.w();
          d.quat[4 * k + 1] = s.inertial_q_body.x();
          d.quat[4 * k + 2] = s.inertial_q_body.y();
          d.quat[4 * k + 3] = s.inertial_q_body.z();
          for (int a = 0; a < 3; ++a) {
            d.pi[3 * k + static_cast<std::size_t>(a)] = s.pi_body[a];
            d.omega[3 * k + static_cast<std::size_t>(a)] = s.omega_body[a];
          }
          // The image of frame t is rendered from exactly the stored quaternion.
          const Eigen::Quaterniond stored(d.quat[4 * k], d.quat[4 * k + 1], d.quat[4 * k + 2], d.quat[4 * k + 3]);
          renderer.render(stored, d.images.data() + k * image_bytes);
        }
        ++done;
      }
    } catch (const std::exception& e) {
      if (!failed.exchange(true)) {
        failure = e.what();
      }
    }
  };
  const std::size_t threads = std::min<std::size_t>(static_cast<std::size_t>(config.threads), n);
  std::vector<std::thread> pool;
  for (std::size_t t = 0; t < threads; ++t) {
    pool.emplace_back(work, n * t / threads, n * (t + 1) / threads);
  }
  while (done.load() < config.n && !failed.load()) {
    if (on_progress) {
      on_progress(done.load());
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  for (std::thread& t : pool) {
    t.join();
  }
  if (failed) {
    throw std::runtime_error("dataset generation failed: " + failure);
  }
  if (on_progress) {
    on_progress(done.load());
  }
  return d;
}

std::string meta_json(const Dataset& d) {
  const DatasetConfig& c = d.config;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(d.body.J);
  json meta;
  meta["format"] = "rbd-dataset";
  meta["version"] = kDatasetFormatVersion;
  meta["generator"] = std::string("rbd-datagen ") + kGeneratorVersion;
  meta["body"] = d.body.name;
  meta["description"] = d.body.description;
  meta["J"] = matrix_json(d.body.J);
  meta["J_inv"] = matrix_json(d.body.J.inverse());
  meta["J_source"] = d.body.J_source;
  meta["mass_model"] = d.body.mass_model;
  meta["J_physically_realisable"] = d.body.physically_realisable;
  const Eigen::Vector3d moments = eig.eigenvalues();
  meta["principal_moments"] = {moments[0], moments[1], moments[2]};
  meta["principal_moments_normalised"] = {moments[0] / moments[2], moments[1] / moments[2], 1.0};
  meta["principal_axes_body"] = matrix_json(eig.eigenvectors());
  meta["dt"] = c.dt;
  meta["steps"] = c.steps;
  meta["n"] = c.n;
  meta["image"] = {c.image_size, c.image_size, 3};
  meta["seed"] = c.seed;
  meta["initial_conditions"] = {
      {"R0", "uniform on SO(3): rejection-sampled uniform point of the unit 4-ball, normalised"},
      {"Pi0", "uniform on the sphere of radius pi_norm: rejection-sampled unit 3-ball, normalised"},
      {"pi_norm", c.pi_norm},
      {"random", "std::mt19937_64(seed) raw output; variates derived with + - * / sqrt only (portable)"}};
  meta["ground_truth"] = {
      {"integrator", "classical RK4 on (q, Pi) in double precision, q renormalised every step"},
      {"substeps_per_frame", c.substeps},
      {"equations", "Pi_dot = Pi x J^-1 Pi; q_dot = 1/2 q (x) (0, Omega); Omega = J^-1 Pi"}};
  meta["camera"] = {{"description", describe(d.camera)},
                    {"distance", d.camera.distance},
                    {"half_fov_deg", d.camera.half_fov_rad * 180.0 / M_PI},
                    {"bounding_radius", d.body.mesh.bounding_radius()}};
  meta["renderer"] = {{"description",
                       "triangle rasteriser with a 1/z depth buffer, sampled at pixel centres at supersample x the "
                       "output size, then OpenCV INTER_AREA down-sampling (uint8, integer factor)"},
                      {"supersample", c.supersample},
                      {"triangles", d.body.mesh.triangles.size()}};
  meta["conventions"] = {
      {"quaternion", "Hamilton, scalar first [w, x, y, z], body -> inertial (v_inertial = q v_body q*)"},
      {"quaternion_sign", "continuous in time along each trajectory (not forced to w >= 0)"},
      {"pi", "body angular momentum, body frame"},
      {"omega", "body angular velocity J^-1 Pi, body frame, rad/s"},
      {"images", "uint8 RGB, row 0 at the top; frame t rendered from quat[:, t]"}};
  const json frames = c.steps + 1;
  meta["files"] = {
      {"images.npy", {{"dtype", "uint8"}, {"shape", {c.n, frames, c.image_size, c.image_size, 3}}}},
      {"quat.npy", {{"dtype", "float64"}, {"shape", {c.n, frames, 4}}}},
      {"pi.npy", {{"dtype", "float64"}, {"shape", {c.n, frames, 3}}}},
      {"omega.npy", {{"dtype", "float64"}, {"shape", {c.n, frames, 3}}}}};
  return meta.dump(2) + "\n";
}

std::vector<std::uint8_t> preview_grid(const Dataset& d, int rows, int frame_stride, int zoom, int* width,
                                       int* height) {
  const int n_rows = std::min(rows, d.config.n);
  const int n_cols = d.config.steps / frame_stride + 1;
  const int s = d.config.image_size;
  const int gap = 2;
  const int cell = s * zoom;
  *width = n_cols * cell + (n_cols + 1) * gap;
  *height = n_rows * cell + (n_rows + 1) * gap;
  std::vector<std::uint8_t> out(static_cast<std::size_t>(*width) * static_cast<std::size_t>(*height) * 3u, 40u);
  const std::size_t frames = static_cast<std::size_t>(d.config.steps) + 1;
  const std::size_t image_bytes = static_cast<std::size_t>(s) * static_cast<std::size_t>(s) * 3u;
  for (int r = 0; r < n_rows; ++r) {
    for (int c = 0; c < n_cols; ++c) {
      const std::uint8_t* img =
          d.images.data() + (static_cast<std::size_t>(r) * frames + static_cast<std::size_t>(c * frame_stride)) * image_bytes;
      for (int y = 0; y < cell; ++y) {
        for (int x = 0; x < cell; ++x) {
          const std::uint8_t* px = img + (static_cast<std::size_t>(y / zoom) * s + static_cast<std::size_t>(x / zoom)) * 3;
          const std::size_t oy = static_cast<std::size_t>(gap + r * (cell + gap) + y);
          const std::size_t ox = static_cast<std::size_t>(gap + c * (cell + gap) + x);
          std::memcpy(&out[(oy * static_cast<std::size_t>(*width) + ox) * 3], px, 3);
        }
      }
    }
  }
  return out;
}

void write_dataset(const Dataset& d, const std::string& out_dir, bool force) {
  const DatasetConfig& c = d.config;
  host::StagingDirectory staging(out_dir, force);
  const std::int64_t n = c.n;
  const std::int64_t frames = c.steps + 1;
  const std::int64_t s = c.image_size;
  host::write_npy(staging.file("images.npy"), host::NpyDtype::kUint8, {n, frames, s, s, 3}, d.images.data(),
                  d.images.size());
  host::write_npy(staging.file("quat.npy"), host::NpyDtype::kFloat64, {n, frames, 4}, d.quat.data(),
                  d.quat.size() * sizeof(double));
  host::write_npy(staging.file("pi.npy"), host::NpyDtype::kFloat64, {n, frames, 3}, d.pi.data(),
                  d.pi.size() * sizeof(double));
  host::write_npy(staging.file("omega.npy"), host::NpyDtype::kFloat64, {n, frames, 3}, d.omega.data(),
                  d.omega.size() * sizeof(double));
  int w = 0;
  int h = 0;
  std::vector<std::uint8_t> grid = preview_grid(d, 6, std::max(1, c.steps / 10), std::max(1, 84 / c.image_size), &w, &h);
  cv::Mat rgb(h, w, CV_8UC3, grid.data());
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  if (!cv::imwrite(staging.file("preview.png"), bgr)) {
    throw std::runtime_error(staging.file("preview.png") + ": cannot write");
  }
  // meta.json last: its presence marks a complete dataset inside the staging directory too.
  host::write_file_atomic(staging.file("meta.json"), meta_json(d));
  staging.commit();
}

}  // namespace rbd::datagen
