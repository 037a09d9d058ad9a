// rbd-predict: run the flight runtime on two frames and predict the motion.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <vector>

#include "atomic_output.h"
#include "frame_io.h"
#include "model_file.h"
#include "npy.h"
#include "rbd/prediction_dump.h"
#include "rbd/predictor.h"
#include "rbd/so3.h"

using rbd::tools::Image;
using rbd::tools::pixel_mse;
using rbd::tools::read_frame;
using rbd::tools::write_strip;

int main(int argc, char** argv) {
  CLI::App app{
      "Run the flight runtime on two consecutive frames: estimate attitude, body rate and momentum, then\n"
      "predict the next --steps frames (RK4 with the model's J) and, with a decoder, their images.\n"
      "Frames come from a dataset trajectory (frames 0 and 1) or from two PNG files. Writes DIR/states.jsonl,\n"
      "DIR/strip.png (ground truth over prediction) and DIR/summary.json; --dump prints every output as\n"
      "exact hex (float bit patterns, image bytes) for bit-exact comparisons."};
  std::string model_path, dataset, out_dir;
  std::vector<std::string> frames;
  std::int64_t traj = 0;
  std::uint32_t steps = 30;
  bool dump = false;
  app.add_option("--model", model_path, "model file (.rbdm)")->required();
  auto* ds = app.add_option("--dataset", dataset, "dataset directory (images.npy)");
  app.add_option("--traj", traj, "trajectory index in the dataset")->capture_default_str();
  auto* fr = app.add_option("--frames", frames, "two frames t and t+1: PNG, or raw H x W x 3 RGB bytes named *.rgb")
                  ->expected(2);
  ds->excludes(fr);
  app.add_option("--steps", steps, "frames to predict after the two given ones")
      ->check(CLI::Range(1u, 100000u))
      ->capture_default_str();
  app.add_option("--out", out_dir, "output directory (created)");
  app.add_flag("--dump", dump, "print every output as exact hex on stdout");
  CLI11_PARSE(app, argc, argv);
  if (dataset.empty() && frames.empty()) {
    std::fprintf(stderr, "rbd-predict: give --dataset D [--traj K] or --frames A.png B.png (see --help)\n");
    return 2;
  }
  try {
    const rbd::tools::ModelFile f(model_path);
    if (f.status != rbd::Status::kOk) {
      std::fprintf(stderr, "rbd-predict: %s: invalid model: %s\n", model_path.c_str(), f.describe_failure().c_str());
      return 1;
    }
    const rbd::Model& m = f.model;
    const std::size_t image_bytes = static_cast<std::size_t>(m.image_height) * m.image_width * m.image_channels;
    Image frame0, frame1;
    std::vector<Image> truth;  // frames 0 .. steps + 1 when known
    if (!dataset.empty()) {
      const rbd::host::NpyFile images(dataset + "/images.npy");
      images.require_shape({-1, -1, m.image_height, m.image_width, m.image_channels});
      const std::int64_t n = images.shape()[0];
      const std::int64_t t = images.shape()[1];
      if (traj < 0 || traj >= n) {
        throw std::runtime_error("--traj " + std::to_string(traj) + " outside [0, " + std::to_string(n) + ")");
      }
      const std::int64_t known = std::min<std::int64_t>(t, static_cast<std::int64_t>(steps) + 2);
      for (std::int64_t k = 0; k < known; ++k) {
        const std::uint8_t* p = images.as_uint8() + (traj * t + k) * static_cast<std::int64_t>(image_bytes);
        truth.emplace_back(p, p + image_bytes);
      }
      if (truth.size() < 2) {
        throw std::runtime_error(dataset + ": trajectories need at least 2 frames");
      }
      frame0 = truth[0];
      frame1 = truth[1];
    } else {
      frame0 = read_frame(frames[0], m);
      frame1 = read_frame(frames[1], m);
    }

    std::vector<std::uint32_t> arena(rbd::required_arena_bytes(m) / 4 + 1);
    rbd::Predictor predictor;
    rbd::Status st = predictor.init(m, arena.data(), arena.size() * 4);
    float latent0[6], latent1[6];
    rbd::Mat3 R1{};
    rbd::EstimatedState s{};
    if (rbd::ok(st)) st = predictor.encode(frame1.data(), image_bytes, &R1, latent1);
    if (rbd::ok(st)) st = predictor.encode(frame0.data(), image_bytes, &s.inertial_R_body, latent0);
    if (rbd::ok(st)) st = predictor.estimate_state(frame0.data(), frame1.data(), image_bytes, &s);
    std::vector<rbd::RigidBodyState> future(steps + 1);
    if (rbd::ok(st)) st = predictor.rollout(s.state(), steps + 1, future.data(), steps + 1);
    if (!rbd::ok(st)) {
      std::fprintf(stderr, "rbd-predict: the runtime returned %s\n", rbd::status_name(st));
      return 1;
    }
    // Predicted images of frames 1 .. steps + 1 (frame 1 was given; it is shown, not scored).
    std::vector<Image> predicted;
    if (m.has_decoder) {
      for (const rbd::RigidBodyState& x : future) {
        Image img(image_bytes);
        st = predictor.decode(rbd::quat_to_matrix(x.inertial_q_body), img.data(), img.size());
        if (!rbd::ok(st)) {
          std::fprintf(stderr, "rbd-predict: decode returned %s\n", rbd::status_name(st));
          return 1;
        }
        predicted.push_back(std::move(img));
      }
    }
    if (dump) {
      // The same writer as the golden vectors (tests/golden), from a fresh predictor state.
      std::vector<rbd::RigidBodyState> states(steps + 1);
      Image scratch(image_bytes);
      auto to_stdout = [](const char* text, std::size_t n) { std::fwrite(text, 1, n, stdout); };
      st = rbd::tools::predict_and_dump(predictor, m, frame0.data(), frame1.data(), image_bytes, steps + 1,
                                        states.data(), scratch.data(), to_stdout);
      if (!rbd::ok(st)) {
        std::fprintf(stderr, "rbd-predict: the runtime returned %s\n", rbd::status_name(st));
        return 1;
      }
    }
    nlohmann::json summary;
    summary["model"] = model_path;
    summary["steps"] = steps;
    summary["omega0"] = {s.omega_body.x, s.omega_body.y, s.omega_body.z};
    summary["pi0"] = {s.pi_body.x, s.pi_body.y, s.pi_body.z};
    double mse_sum = 0.0;
    std::size_t scored = 0;
    for (std::size_t k = 2; k < truth.size() && k - 1 < predicted.size(); ++k) {
      mse_sum += pixel_mse(truth[k], predicted[k - 1]);
      ++scored;
    }
    if (scored > 0) {
      summary["pixel_mse_x1e3"] = 1e3 * mse_sum / static_cast<double>(scored);
      summary["scored_frames"] = scored;
    }
    if (!out_dir.empty()) {
      std::filesystem::create_directories(out_dir);
      std::string lines;
      auto line = [&](std::size_t t, const rbd::Quat& q, const rbd::Vec3& pi, const rbd::Vec3& omega) {
        nlohmann::json j{{"t", t}, {"q", {q.w, q.x, q.y, q.z}}, {"pi", {pi.x, pi.y, pi.z}}, {"omega", {omega.x, omega.y, omega.z}}};
        lines += j.dump() + "\n";
      };
      line(0, s.inertial_q_body, s.pi_body, s.omega_body);
      for (std::size_t k = 0; k < future.size(); ++k) {
        line(k + 1, future[k].inertial_q_body, future[k].pi_body,
             rbd::body_angular_velocity_from_momentum(future[k].pi_body, m.inertia.J_inv));
      }
      rbd::host::write_file_atomic(out_dir + "/states.jsonl", lines);
      std::vector<Image> top = truth.empty() ? std::vector<Image>{frame0, frame1} : truth;
      std::vector<Image> bottom;
      if (!predicted.empty()) {
        bottom.push_back(frame0);
        bottom.insert(bottom.end(), predicted.begin(), predicted.end());
      }
      write_strip(out_dir + "/strip.png", top, bottom, static_cast<int>(m.image_height), static_cast<int>(m.image_width));
      rbd::host::write_file_atomic(out_dir + "/summary.json", summary.dump(2) + "\n");
    }
    if (!dump) {
      std::printf("omega0 = (%.4f, %.4f, %.4f) rad/s, |Pi0| = %.4f", static_cast<double>(s.omega_body.x),
                  static_cast<double>(s.omega_body.y), static_cast<double>(s.omega_body.z),
                  static_cast<double>(rbd::casimir_norm(s.pi_body)));
      if (summary.contains("pixel_mse_x1e3")) {
        std::printf(", pixel MSE x1e3 over frames 2..%zu = %.3f", scored + 1, summary["pixel_mse_x1e3"].get<double>());
      }
      std::printf("%s%s\n", out_dir.empty() ? "" : "; wrote ", out_dir.c_str());
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rbd-predict: %s\n", e.what());
    return 1;
  }
}
