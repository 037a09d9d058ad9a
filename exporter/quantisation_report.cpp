#include "quantisation_report.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>

#include "atomic_output.h"
#include "attitude_noise.h"
#include "bias_correction.h"
#include "progress.h"
#include "rbd/limits.h"
#include "rbd/so3.h"

namespace rbd::exporter {

std::string warn_unless_recorded_dataset(const char* tool, const std::string& data_dir, const ModelSpec& spec) {
  const std::string hash = dataset_fnv1a(data_dir);
  if (!spec.dataset_hash.empty() && hash != spec.dataset_hash) {
    std::fprintf(stderr, "%s: warning: %s (%s) is not the dataset the model records (%s, %s)\n", tool, data_dir.c_str(),
                 hash.c_str(), spec.dataset.c_str(), spec.dataset_hash.c_str());
  }
  return hash;
}

trainer::Split split_or_default(const trainer::Dataset& data, const std::string& split_file) {
  return split_file.empty() ? trainer::make_split(data.trajectories(), 0)
                            : trainer::split_from_json(nlohmann::json::parse(rbd::host::read_file(split_file)));
}

std::string dataset_fnv1a(const std::string& dir) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (const char* f : {"meta.json", "images.npy", "quat.npy", "pi.npy", "omega.npy"}) {
    std::ifstream in(dir + "/" + f, std::ios::binary);
    std::vector<char> buf(1 << 20);
    while (in) {
      in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
      for (std::streamsize i = 0; i < in.gcount(); ++i) {
        h ^= static_cast<unsigned char>(buf[static_cast<std::size_t>(i)]);
        h *= 0x100000001b3ull;
      }
    }
  }
  char out[32];
  std::snprintf(out, sizeof out, "fnv1a64:%016llx", static_cast<unsigned long long>(h));
  return out;
}


std::vector<std::vector<std::uint8_t>> calibration_frames(const rbd::trainer::Dataset& data,
                                                          const rbd::trainer::Split& split, int n) {
  std::vector<std::vector<std::uint8_t>> frames;
  const std::size_t bytes = static_cast<std::size_t>(data.image_bytes());
  for (int i = 0; i < n; ++i) {
    const std::int64_t k = split.train[static_cast<std::size_t>(i) % split.train.size()];
    const std::int64_t t = (static_cast<std::int64_t>(i) * 7) % data.frames();
    frames.emplace_back(data.image(k, t), data.image(k, t) + bytes);
  }
  return frames;
}

std::vector<double> latent_difference_deg(RuntimeModel& a, RuntimeModel& b, const rbd::trainer::Dataset& data,
                                          const std::vector<std::int64_t>& trajectories, std::int64_t step) {
  const std::size_t bytes = static_cast<std::size_t>(data.image_bytes());
  std::vector<double> angles;
  for (std::int64_t k : trajectories) {
    for (std::int64_t t = 0; t < data.frames(); t += step) {
      rbd::Mat3 Ra{}, Rb{};
      if (a.predictor.encode(data.image(k, t), bytes, &Ra) != rbd::Status::kOk ||
          b.predictor.encode(data.image(k, t), bytes, &Rb) != rbd::Status::kOk) {
        continue;
      }
      Eigen::Matrix3d ea, eb;
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
          ea(r, c) = static_cast<double>(Ra.m[r][c]);
          eb(r, c) = static_cast<double>(Rb.m[r][c]);
        }
      angles.push_back(Eigen::AngleAxisd(ea.transpose() * eb).angle() * 180.0 / M_PI);
    }
  }
  return angles;
}

std::optional<double> runtime_rollout_mse(RuntimeModel& rt, const rbd::trainer::Dataset& data, std::int64_t k,
                                          std::int64_t horizon) {
  const std::size_t bytes = static_cast<std::size_t>(data.image_bytes());
  rbd::EstimatedState s{};
  if (rt.predictor.estimate_state(data.image(k, 0), data.image(k, 1), bytes, &s) != rbd::Status::kOk) {
    return std::nullopt;
  }
  std::vector<rbd::RigidBodyState> future(static_cast<std::size_t>(horizon + 1));
  if (rt.predictor.rollout(s.state(), static_cast<std::uint32_t>(horizon + 1), future.data(),
                           static_cast<std::uint32_t>(horizon + 1)) != rbd::Status::kOk) {
    return std::nullopt;
  }
  std::vector<std::uint8_t> img(bytes);
  double sum = 0.0;
  for (std::int64_t t = 2; t <= horizon + 1; ++t) {
    (void)rt.predictor.decode(rbd::quat_to_matrix(future[static_cast<std::size_t>(t - 1)].inertial_q_body), img.data(),
                              bytes);
    const std::uint8_t* truth = data.image(k, t);
    double e = 0.0;
    for (std::size_t i = 0; i < bytes; ++i) {
      const double d = (static_cast<double>(img[i]) - static_cast<double>(truth[i])) / 255.0;
      e += d * d;
    }
    sum += e / static_cast<double>(bytes);
  }
  return sum / static_cast<double>(horizon);
}


std::pair<double, double> mean_std(const std::vector<double>& v) {
  double m = 0.0, s = 0.0;
  if (v.empty()) return {m, s};
  for (double x : v) m += x / static_cast<double>(v.size());
  for (double x : v) s += (x - m) * (x - m) / static_cast<double>(v.size());
  return {m, std::sqrt(s)};
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

Int8Comparison compare_int8_with_f32(RuntimeModel& f32, RuntimeModel& int8, const rbd::trainer::Dataset& data,
                                     const std::vector<std::int64_t>& trajectories, std::int64_t horizon) {
  Int8Comparison c;
  c.horizon = std::min<std::int64_t>(horizon, data.frames() - 2);
  c.latent_deg = latent_difference_deg(f32, int8, data, trajectories);
  rbd::host::ProgressBar bar("report", static_cast<std::int64_t>(trajectories.size()));
  std::int64_t done = 0;
  for (std::int64_t k : trajectories) {
    const std::optional<double> e32 = runtime_rollout_mse(f32, data, k, c.horizon);
    const std::optional<double> e8 = runtime_rollout_mse(int8, data, k, c.horizon);
    c.refused_f32 += !e32;
    c.refused_int8 += !e8;
    if (e32 && e8) {
      c.mse_f32.push_back(1e3 * *e32);
      c.mse_int8.push_back(1e3 * *e8);
    }
    bar.update(++done);
  }
  bar.finish();
  return c;
}

void add_int8_report(nlohmann::json* report, const std::string& f32_path, const std::string& int8_path,
                     const RuntimeModel& f32, const RuntimeModel& int8, const Int8Comparison& c) {
  const std::size_t f32_bytes = f32.model.file_bytes, int8_bytes = int8.model.file_bytes;
  (*report)["files"] = {{"f32", f32_path}, {"int8", int8_path}, {"f32_bytes", f32_bytes}, {"int8_bytes", int8_bytes},
                        {"int8_over_f32", static_cast<double>(int8_bytes) / static_cast<double>(f32_bytes)}};
  (*report)["arena_bytes"] = {{"f32", rbd::required_arena_bytes(f32.model)},
                              {"int8", rbd::required_arena_bytes(int8.model)}};
  const double max_angle = c.latent_deg.empty() ? 0.0 : *std::max_element(c.latent_deg.begin(), c.latent_deg.end());
  (*report)["int8_vs_f32_latent_attitude_deg"] = {
      {"median", median(c.latent_deg)}, {"max", max_angle}, {"frames", c.latent_deg.size()}};
  const auto [m32, s32] = mean_std(c.mse_f32);
  const auto [m8, s8] = mean_std(c.mse_int8);
  (*report)["pixel_mse_x1e3"] = {{"horizon", c.horizon},
                                 {"trajectories", c.mse_f32.size()},
                                 {"refused_by_the_runtime", {{"f32", c.refused_f32}, {"int8", c.refused_int8}}},
                                 {"f32", {{"mean", m32}, {"std", s32}}},
                                 {"int8", {{"mean", m8}, {"std", s8}}},
                                 {"int8_over_f32", m32 > 0 ? m8 / m32 : 0.0}};
}

void print_int8_comparison(const Int8Comparison& c) {
  const double max_angle = c.latent_deg.empty() ? 0.0 : *std::max_element(c.latent_deg.begin(), c.latent_deg.end());
  std::printf("int8 vs float32 latent attitude: median %.3f deg, max %.3f deg over %zu test frames\n",
              median(c.latent_deg), max_angle, c.latent_deg.size());
  const auto [m32, s32] = mean_std(c.mse_f32);
  const auto [m8, s8] = mean_std(c.mse_int8);
  std::printf("%lld-step pixel MSE x1e3 on %zu test trajectories (runtime, from frames 0 and 1): float32 %.3f +- %.3f, "
              "int8 %.3f +- %.3f\n",
              static_cast<long long>(c.horizon), c.mse_f32.size(), m32, s32, m8, s8);
  if (c.refused_f32 + c.refused_int8 > 0) {
    std::printf("refused by the runtime (two-frame state or rollout), left out of both: float32 %d, int8 %d\n",
                c.refused_f32, c.refused_int8);
  }
}

namespace {

nlohmann::json bias_correction_entry(const BiasCorrectionResult& b) {
  std::printf("bias correction: encoder cost %.4g -> %.4g (%s), decoder pixel MSE %.4g -> %.4g (%s)\n",
              b.encoder_before, b.encoder_after, b.encoder_kept ? "kept" : "not kept", b.decoder_before,
              b.decoder_after, b.decoder_kept ? "kept" : "not kept");
  return {{"method", "channel means"},
          {"layers_corrected", b.layers_corrected},
          {"largest_shift", b.largest_shift},
          {"encoder_capped_chordal_sq",
           {{"before", b.encoder_before}, {"corrected", b.encoder_after}, {"kept", b.encoder_kept}}},
          {"decoder_pixel_mse", {{"before", b.decoder_before}, {"corrected", b.decoder_after}, {"kept", b.decoder_kept}}}};
}

}  // namespace

std::string quantise_int8(const ModelSpec& spec, const std::string& f32_model_bytes,
                          const std::vector<std::vector<std::uint8_t>>& calibration_frames, Calibration* cal,
                          const Int8Steps& steps, nlohmann::json* report, ModelSpec* int8_spec) {
  if (steps.range_search != "output" && steps.range_search != "none") {
    throw std::invalid_argument("range search: none or output, not " + steps.range_search);
  }
  nlohmann::json search = {{"method", steps.range_search}};
  if (steps.range_search == "output") {
    const RangeSearchResult r = search_ranges(spec, f32_model_bytes, calibration_frames, cal);
    search.update({{"frames", r.frames}, {"evaluations", r.evaluations}, {"changes_kept", r.changed},
                   {"encoder_capped_chordal_sq", {{"before", r.encoder_before}, {"after", r.encoder_after}}},
                   {"decoder_pixel_mse", {{"before", r.decoder_before}, {"after", r.decoder_after}}}});
    std::printf("range search: encoder cost %.4g -> %.4g, decoder pixel MSE %.4g -> %.4g (%zu evaluations)\n",
                r.encoder_before, r.encoder_after, r.decoder_before, r.decoder_after, r.evaluations);
  }
  (*report)["range_search"] = search;
  if (!steps.bias_correction) {
    (*report)["bias_correction"] = {{"method", "none"}};
    if (int8_spec != nullptr) *int8_spec = spec;
    return build_int8_model(spec, *cal);
  }
  BiasCorrectionResult b;
  const ModelSpec corrected = correct_int8_biases(spec, f32_model_bytes, calibration_frames, *cal, &b);
  (*report)["bias_correction"] = bias_correction_entry(b);
  if (int8_spec != nullptr) *int8_spec = corrected;
  return build_int8_model(corrected, *cal);
}

std::vector<std::vector<const std::uint8_t*>> noise_sequences(const rbd::trainer::Dataset& data,
                                                              const std::vector<std::int64_t>& trajectories,
                                                              std::int64_t window) {
  const std::int64_t n = std::min(window, data.frames());
  std::vector<std::vector<const std::uint8_t*>> sequences;
  for (std::int64_t k : trajectories) {
    std::vector<const std::uint8_t*> frames;
    for (std::int64_t t = 0; t < n; ++t) frames.push_back(data.image(k, t));
    sequences.push_back(std::move(frames));
  }
  return sequences;
}

std::string add_attitude_noise(const std::string& model_bytes, ModelSpec spec,
                               const std::vector<std::vector<const std::uint8_t*>>& sequences,
                               std::size_t image_bytes, std::uint32_t observe,
                               const std::function<std::string(const ModelSpec&)>& build, nlohmann::json* entry) {
  // Sequences too short for 3 seen frames and 2 predicted ones: none stored.
  const std::size_t window = sequences.empty() ? 0 : sequences.front().size();
  observe = static_cast<std::uint32_t>(std::min<std::size_t>(observe, window < 2 ? 0 : window - 2));
  if (observe < 3) {
    std::fprintf(stderr, "warning: validation sequences of %zu frames: too short to calibrate the attitude noise; "
                 "none stored\n", window);
    *entry = {{"stored", false}, {"reason", "validation sequences of " + std::to_string(window) + " frames"}};
    return build(spec);
  }
  const AttitudeNoiseCalibration cal = calibrate_attitude_noise(model_bytes, sequences, image_bytes, observe);
  // An encoder whose residuals are beyond a radian has learned no attitude:
  // its file keeps no noise, and a filter on it has only the defaults.
  const bool stored = cal.noise.measurement_sigma > 0.0f && cal.noise.measurement_sigma <= rbd::kMaxMeasurementSigma;
  if (stored) {
    spec.attitude_noise = cal.noise;
  } else {
    std::fprintf(stderr, "warning: attitude noise %.3g rad is beyond %.3g rad: not stored in the file\n",
                 static_cast<double>(cal.noise.measurement_sigma), static_cast<double>(rbd::kMaxMeasurementSigma));
  }
  *entry = {{"stored", stored},
            {"measurement_sigma_rad", cal.noise.measurement_sigma},
            {"measurement_sigma_deg", static_cast<double>(cal.noise.measurement_sigma) * 180.0 / M_PI},
            {"window", cal.noise.window},
            {"observed", cal.noise.observed},
            {"residuals", cal.noise.residuals},
            {"sigma_grid_deg", std::vector<double>(std::begin(kNoiseSigmaGridDeg), std::end(kNoiseSigmaGridDeg))},
            {"prediction_error_deg", cal.prediction_error_deg},
            {"fit_residual_scale_deg", cal.residual_scale_rad * 180.0 / M_PI},
            {"sequences", cal.sequences},
            {"sequences_failed", cal.sequences_failed},
            {"median_residual_deg", cal.median_residual_deg},
            {"p90_residual_deg", cal.p90_residual_deg},
            {"fit_residuals_beyond_gate_fraction", cal.beyond_gate_fraction}};
  return build(spec);
}

void print_attitude_noise(const nlohmann::json& noise) {
  for (const char* file : {"f32", "int8"}) {
    if (!noise.contains(file)) continue;
    const nlohmann::json& e = noise.at(file);
    if (!e.contains("measurement_sigma_deg")) continue;
    std::printf("attitude noise, %s: sigma %.2f deg per axis, the filter's best prediction of frames %u..%u from "
                "0..%u (%zu sequences, %zu not encoded); the state fit's residuals: scale %.2f deg, median %.2f deg\n",
                file, e.at("measurement_sigma_deg").get<double>(), e.at("observed").get<unsigned>(),
                e.at("window").get<unsigned>() - 1, e.at("observed").get<unsigned>() - 1,
                e.at("sequences").get<std::size_t>(), e.at("sequences_failed").get<std::size_t>(),
                e.at("fit_residual_scale_deg").get<double>(), e.at("median_residual_deg").get<double>());
  }
}

}  // namespace rbd::exporter
