#include "schedule.h"

#include <cstdlib>
#include <sstream>
#include <stdexcept>
#include <utility>

namespace rbd::trainer {
namespace {

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\n");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t\n");
  return s.substr(a, b - a + 1);
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, sep)) out.push_back(trim(item));
  return out;
}

double number(const std::string& key, const std::string& value, const std::string& stage) {
  char* end = nullptr;
  const double v = std::strtod(value.c_str(), &end);
  if (value.empty() || end == nullptr || *end != '\0' || !(v >= 0.0)) {
    throw std::runtime_error("--schedule stage '" + stage + "': " + key + " must be a number >= 0, got '" + value + "'");
  }
  return v;
}

// The loss weights by their schedule key.
constexpr std::pair<const char*, double StageWeights::*> kWeightKeys[] = {
    {"ae", &StageWeights::ae},         {"dyn", &StageWeights::dyn},
    {"latent_r", &StageWeights::latent_r}, {"latent_pi", &StageWeights::latent_pi},
    {"spread", &StageWeights::spread}, {"rotate", &StageWeights::rotate},
    {"consensus", &StageWeights::consensus}, {"conservation", &StageWeights::conservation},
    {"fit", &StageWeights::fit}, {"chart", &StageWeights::chart}};

double* weight_of(StageWeights& weights, const std::string& key) {
  for (const auto& [name, member] : kWeightKeys) {
    if (key == name) return &(weights.*member);
  }
  return nullptr;
}

Stage parse_stage(const std::string& text, std::int64_t max_seq_len) {
  Stage st;
  for (const std::string& field : split(text, ',')) {
    const auto eq = field.find('=');
    if (eq == std::string::npos) throw std::runtime_error("--schedule stage '" + text + "': '" + field + "' is not KEY=VALUE");
    const std::string key = trim(field.substr(0, eq)), value = trim(field.substr(eq + 1));
    const double v = number(key, value, text);
    if (key == "until") {
      st.until_windows = static_cast<std::int64_t>(v);
    } else if (key == "seq") {
      st.seq_len = static_cast<std::int64_t>(v);
      if (st.seq_len < 3 || st.seq_len > max_seq_len) {
        throw std::runtime_error("--schedule stage '" + text + "': seq must be in [3, --seq-len " +
                                 std::to_string(max_seq_len) + "]");
      }
    } else if (key == "lr") {
      st.lr = v;
      if (!(st.lr > 0.0)) throw std::runtime_error("--schedule stage '" + text + "': lr must be > 0");
    } else if (key == "lr_decoder") {
      st.lr_decoder = v;
      if (!(st.lr_decoder > 0.0)) throw std::runtime_error("--schedule stage '" + text + "': lr_decoder must be > 0");
    } else if (key == "roll") {
      st.rollout_frames = static_cast<std::int64_t>(v);
      if (st.rollout_frames < 3) throw std::runtime_error("--schedule stage '" + text + "': roll must be >= 3");
    } else if (key == "fit_scale") {
      st.fit_robust_scale = v;
      if (!(v >= 0.0)) throw std::runtime_error("--schedule stage '" + text + "': fit_scale must be >= 0");
    } else if (key == "fit_norm") {
      if (v != 0.0 && v != 1.0) throw std::runtime_error("--schedule stage '" + text + "': fit_norm must be 0 or 1");
      st.fit_per_motion = v == 1.0;
    } else if (key == "ae_hold") {
      if (v != 0.0 && v != 1.0) throw std::runtime_error("--schedule stage '" + text + "': ae_hold must be 0 or 1");
      st.ae_decoder_only = v == 1.0;
    } else if (key == "encoder_eval") {
      if (v != 0.0 && v != 1.0) throw std::runtime_error("--schedule stage '" + text + "': encoder_eval must be 0 or 1");
      st.encoder_eval = v == 1.0;
    } else if (key == "fit_starts") {
      st.fit_starts = static_cast<std::int64_t>(v);
      if (st.fit_starts < 1 || st.fit_starts > 16 || static_cast<double>(st.fit_starts) != v) {
        throw std::runtime_error("--schedule stage '" + text + "': fit_starts must be a whole number in [1, 16]");
      }
    } else if (key == "stride") {
      st.frame_stride = static_cast<std::int64_t>(v);
      if (st.frame_stride < 1 || static_cast<double>(st.frame_stride) != v) {
        throw std::runtime_error("--schedule stage '" + text + "': stride must be a whole number >= 1");
      }
    } else if (double* weight = weight_of(st.weights, key)) {
      *weight = v;
    } else {
      throw std::runtime_error("--schedule stage '" + text + "': unknown key '" + key +
                               "' (until, seq, lr, lr_decoder, roll, stride, fit_scale, fit_starts, fit_norm, ae_hold, encoder_eval, ae, dyn, latent_r, latent_pi, spread, rotate, consensus, conservation, fit, chart)");
    }
  }
  if (st.seq_len == 0) st.seq_len = max_seq_len;
  if ((st.seq_len - 1) / st.frame_stride + 1 < 3) {
    throw std::runtime_error("--schedule stage '" + text + "': stride " + std::to_string(st.frame_stride) +
                             " keeps fewer than 3 of the window's " + std::to_string(st.seq_len) + " frames");
  }
  const StageWeights& w = st.weights;
  double total = 0.0;
  for (const auto& entry : kWeightKeys) total += w.*entry.second;
  if (!(total > 0.0)) {
    throw std::runtime_error("--schedule stage '" + text + "': all loss weights are zero");
  }
  return st;
}

}  // namespace

std::vector<Stage> parse_schedule(const std::string& text, std::int64_t max_seq_len) {
  std::vector<Stage> stages;
  for (const std::string& part : split(text, ';')) {
    if (part.empty()) continue;
    stages.push_back(parse_stage(part, max_seq_len));
  }
  if (stages.empty()) throw std::runtime_error("--schedule: no stages");
  for (std::size_t i = 0; i + 1 < stages.size(); ++i) {
    if (stages[i].until_windows <= 0) throw std::runtime_error("--schedule: every stage but the last needs until=N > 0");
    if (i > 0 && stages[i].until_windows <= stages[i - 1].until_windows) {
      throw std::runtime_error("--schedule: the until= values must increase");
    }
  }
  if (stages.back().until_windows >= 0) throw std::runtime_error("--schedule: the last stage runs to the end (no until=)");
  return stages;
}

std::size_t stage_index(const std::vector<Stage>& stages, std::int64_t windows_seen) {
  for (std::size_t i = 0; i + 1 < stages.size(); ++i) {
    if (windows_seen < stages[i].until_windows) return i;
  }
  return stages.empty() ? 0 : stages.size() - 1;
}

}  // namespace rbd::trainer
