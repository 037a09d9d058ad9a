#include "range_search.h"

#include <algorithm>
#include <cstring>
#include <optional>
#include <stdexcept>

#include "progress.h"
#include "rbd/so3.h"

namespace rbd::exporter {

RuntimeModel::RuntimeModel(const std::string& bytes) : words((bytes.size() + 3) / 4) {
  std::memcpy(words.data(), bytes.data(), bytes.size());
  rbd::ModelCheck why{};
  if (rbd::load_model(reinterpret_cast<const std::uint8_t*>(words.data()), bytes.size(), &model, &why) !=
      rbd::Status::kOk) {
    throw std::runtime_error(std::string("the model file does not verify: ") + why.reason);
  }
  arena.resize(rbd::required_arena_bytes(model) / 4 + 1);
  if (predictor.init(model, arena.data(), arena.size() * 4) != rbd::Status::kOk) {
    throw std::runtime_error("predictor init failed");
  }
}

namespace {
constexpr double kChordalCap = 1.0;  // ||R_a - R_b||_F^2 = 8 sin^2(angle / 2): about 41 degrees
}  // namespace

OutputReference make_output_reference(const std::string& f32_model_bytes, const std::vector<std::vector<std::uint8_t>>& images) {
  RuntimeModel f32(f32_model_bytes);
  OutputReference ref;
  ref.image_bytes = static_cast<std::size_t>(f32.model.image_height) * f32.model.image_width * f32.model.image_channels;
  for (const std::vector<std::uint8_t>& img : images) {
    rbd::Mat3 R{};
    if (f32.predictor.encode(img.data(), img.size(), &R) != rbd::Status::kOk) continue;
    ref.images.push_back(&img);
    ref.inertial_R_body.push_back(R);
    if (f32.model.has_decoder) {
      std::vector<std::uint8_t> out(ref.image_bytes);
      if (f32.predictor.decode(R, out.data(), out.size()) != rbd::Status::kOk) {
        throw std::runtime_error("range search: the float32 decoder failed");
      }
      ref.decoded.push_back(std::move(out));
    }
  }
  if (ref.images.empty()) throw std::runtime_error("range search: the float32 encoder encodes no calibration frame");
  return ref;
}

double int8_encoder_cost(RuntimeModel& q, const OutputReference& ref) {
  double sum = 0.0;
  for (std::size_t i = 0; i < ref.images.size(); ++i) {
    rbd::Mat3 R{};
    if (q.predictor.encode(ref.images[i]->data(), ref.images[i]->size(), &R) != rbd::Status::kOk) {
      sum += kChordalCap;
      continue;
    }
    double e = 0.0;
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) {
        const double d = static_cast<double>(R.m[r][c]) - static_cast<double>(ref.inertial_R_body[i].m[r][c]);
        e += d * d;
      }
    sum += std::min(e, kChordalCap);
  }
  return sum / static_cast<double>(ref.images.size());
}

double int8_decoder_cost(RuntimeModel& q, const OutputReference& ref) {
  std::vector<std::uint8_t> out(ref.image_bytes);
  double sum = 0.0;
  for (std::size_t i = 0; i < ref.decoded.size(); ++i) {
    if (q.predictor.decode(ref.inertial_R_body[i], out.data(), out.size()) != rbd::Status::kOk) {
      throw std::runtime_error("range search: an int8 decoder failed");
    }
    std::int64_t e = 0;
    for (std::size_t p = 0; p < out.size(); ++p) {
      const std::int64_t d = static_cast<std::int64_t>(out[p]) - static_cast<std::int64_t>(ref.decoded[i][p]);
      e += d * d;
    }
    sum += static_cast<double>(e) / (255.0 * 255.0 * static_cast<double>(out.size()));
  }
  return sum / static_cast<double>(ref.decoded.size());
}

namespace {


// Tensors whose range the int8 file uses: the outputs of layers that
// requantise (pooling and up-sampling keep their input's); the encoder's
// last layer, with float_latent, writes float32.
std::vector<std::size_t> searchable_tensors(const FloatNetwork& net, bool float_output_last) {
  std::vector<std::size_t> t;
  for (std::size_t i = 0; i < net.layers.size(); ++i) {
    const LayerType type = net.layers[i].type;
    if (type == LayerType::kMaxPool2d || type == LayerType::kUpsample) continue;
    if (float_output_last && i + 1 == net.layers.size()) continue;
    t.push_back(i + 1);
  }
  return t;
}

// The candidate ranges for one tensor: each factor on both ends, on the
// upper end alone and, where the range reaches below zero, on the lower end.
std::vector<Range> candidates(const Range& r, const std::vector<double>& factors) {
  std::vector<Range> out;
  for (double f : factors) {
    out.push_back({r.min * f, r.max * f, true});
    out.push_back({r.min, r.max * f, true});
    if (r.min < 0.0) out.push_back({r.min * f, r.max, true});
  }
  return out;
}

struct NetworkSearch {
  const ModelSpec& spec;
  const OutputReference& ref;
  Calibration* cal;
  int network;  // 0 encoder, 1 decoder
  RangeSearchResult* result;

  double cost() {
    RuntimeModel q(build_int8_model(spec, *cal));
    ++result->evaluations;
    return network == 0 ? int8_encoder_cost(q, ref) : int8_decoder_cost(q, ref);
  }

  // One coordinate-descent pass; returns the number of tensors changed.
  std::size_t sweep(const std::vector<std::size_t>& tensors, const std::vector<double>& factors, double* best,
                    rbd::host::ProgressBar* bar, std::int64_t* done) {
    std::vector<Range>& ranges = network == 0 ? cal->encoder : cal->decoder;
    std::size_t changed = 0;
    for (std::size_t t : tensors) {
      const Range start = ranges[t];
      Range kept = start;
      for (const Range& c : candidates(start, factors)) {
        ranges[t] = c;
        const double e = cost();
        if (e < *best) {
          *best = e;
          kept = c;
        }
      }
      ranges[t] = kept;
      changed += (kept.min != start.min || kept.max != start.max) ? 1 : 0;
      if (bar != nullptr) bar->update(++*done);
    }
    return changed;
  }
};

}  // namespace

RangeSearchResult search_ranges(const ModelSpec& spec, const std::string& f32_model_bytes,
                                const std::vector<std::vector<std::uint8_t>>& images, Calibration* cal,
                                const RangeSearchOptions& options) {
  if (cal == nullptr) throw std::invalid_argument("search_ranges: no calibration");
  const OutputReference ref = make_output_reference(f32_model_bytes, images);
  RangeSearchResult result;
  result.frames = ref.images.size();
  const std::vector<std::size_t> tensors[2] = {
      searchable_tensors(spec.encoder, spec.float_latent),
      spec.decoder ? searchable_tensors(*spec.decoder, false) : std::vector<std::size_t>{}};
  const std::int64_t total =
      static_cast<std::int64_t>(options.sweeps) * static_cast<std::int64_t>(tensors[0].size() + tensors[1].size());
  std::optional<rbd::host::ProgressBar> bar;
  if (options.show_progress) bar.emplace("range search", total);
  std::int64_t done = 0;
  for (int n = 0; n < 2; ++n) {
    if (n == 1 && !spec.decoder) break;
    NetworkSearch s{spec, ref, cal, n, &result};
    double best = s.cost();
    (n == 0 ? result.encoder_before : result.decoder_before) = best;
    for (int k = 0; k < options.sweeps; ++k) {
      const std::size_t changed = s.sweep(tensors[n], options.factors, &best, bar ? &*bar : nullptr, &done);
      result.changed += changed;
      if (changed == 0) {
        done += static_cast<std::int64_t>(tensors[n].size()) * (options.sweeps - 1 - k);
        break;
      }
    }
    (n == 0 ? result.encoder_after : result.decoder_after) = best;
  }
  if (bar) {
    bar->update(total);
    bar->finish();
  }
  return result;
}

}  // namespace rbd::exporter
