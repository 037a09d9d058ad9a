#include "bias_correction.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "range_search.h"
#include "rbd/detmath.h"
#include "rbd/network.h"

namespace rbd::exporter {
namespace {

bool corrected_type(LayerType t) { return t == LayerType::kConv2d || t == LayerType::kDense; }

// Per-channel sums of one layer's output over the frames a pass runs.
struct ChannelSums {
  std::uint32_t layer = 0, channels = 0, per_channel = 0;
  bool float_output = false;   // the layer writes float32 (a float32 file, or the int8 encoder's latent)
  QuantParams quant{1.0f, 0};  // its output quantisation otherwise
  std::vector<double> sum;
  std::size_t frames = 0;
};

void add_layer_output(void* context, std::uint32_t layer, const void* output, std::uint32_t elements) {
  auto* s = static_cast<ChannelSums*>(context);
  if (layer != s->layer) return;
  if (elements != s->channels * s->per_channel) throw std::logic_error("bias correction: the layer's size differs");
  for (std::uint32_t c = 0; c < s->channels; ++c) {
    double total = 0.0;
    for (std::uint32_t p = 0; p < s->per_channel; ++p) {
      const std::size_t k = static_cast<std::size_t>(c) * s->per_channel + p;
      total += s->float_output ? static_cast<double>(static_cast<const float*>(output)[k])
                               : static_cast<double>(s->quant.scale) *
                                     (static_cast<int>(static_cast<const std::int8_t*>(output)[k]) - s->quant.zero_point);
    }
    s->sum[c] += total;
  }
  ++s->frames;
}

// Writes one network input into buffer 0 as the predictor does: the frame
// (encoder), or the attitude's first two columns (decoder).
void write_input(const RuntimeModel& m, int network, const OutputReference& ref, std::size_t frame,
                 QuantParams decoder_input, void* buffer) {
  const bool f32 = m.model.number_type == rbd::NumberType::kFloat32;
  if (network == 0) {
    const std::vector<std::uint8_t>& img = *ref.images[frame];
    const std::size_t pixels = static_cast<std::size_t>(m.model.image_height) * m.model.image_width;
    const std::uint32_t C = m.model.image_channels;
    for (std::uint32_t c = 0; c < C; ++c) {
      for (std::size_t p = 0; p < pixels; ++p) {
        const std::uint8_t v = img[p * C + c];
        if (f32) {
          static_cast<float*>(buffer)[c * pixels + p] = static_cast<float>(v) * (1.0f / 255.0f);
        } else {
          static_cast<std::int8_t*>(buffer)[c * pixels + p] = static_cast<std::int8_t>(static_cast<int>(v) - 128);
        }
      }
    }
    return;
  }
  const rbd::Mat3& R = ref.inertial_R_body[frame];
  const float z[6] = {R.m[0][0], R.m[1][0], R.m[2][0], R.m[0][1], R.m[1][1], R.m[2][1]};
  for (int i = 0; i < 6; ++i) {
    if (f32) {
      static_cast<float*>(buffer)[i] = z[i];
    } else {
      const std::int64_t q =
          static_cast<std::int64_t>(rbd::detmath::round_to_int(z[i] / decoder_input.scale)) + decoder_input.zero_point;
      static_cast<std::int8_t*>(buffer)[i] = static_cast<std::int8_t>(std::clamp<std::int64_t>(q, -128, 127));
    }
  }
}

// The mean of each output channel of `layer` of the network, over the
// reference's frames (encoder) or attitudes (decoder).
std::vector<double> channel_means(RuntimeModel& m, int network, std::uint32_t layer, const TensorShape& shape,
                                  const Calibration& cal, bool float_output, const OutputReference& ref) {
  ChannelSums s;
  s.layer = layer;
  s.channels = shape.channels;
  s.per_channel = shape.height * shape.width;
  s.float_output = float_output;
  const std::vector<Range>& ranges = network == 0 ? cal.encoder : cal.decoder;
  if (!float_output) s.quant = choose_quant(ranges.at(layer + 1));
  s.sum.assign(s.channels, 0.0);
  const std::size_t element_bytes = m.model.number_type == rbd::NumberType::kFloat32 ? 4 : 1;
  const std::size_t first = std::max(m.model.encoder.buffer_elements[0],
                                     m.model.has_decoder ? m.model.decoder.buffer_elements[0] : 0u);
  auto* base = reinterpret_cast<std::uint8_t*>(m.arena.data());
  void* const buffers[2] = {base, base + ((first * element_bytes + 3) & ~static_cast<std::size_t>(3))};
  const std::size_t frames = network == 0 ? ref.images.size() : ref.inertial_R_body.size();
  const QuantParams decoder_input = network == 1 ? choose_quant(cal.decoder.at(0)) : QuantParams{1.0f, 0};
  for (std::size_t f = 0; f < frames; ++f) {
    write_input(m, network, ref, f, decoder_input, buffers[0]);
    const void* out = nullptr;
    if (rbd::run_network(m.model, network == 0 ? rbd::NetworkId::kEncoder : rbd::NetworkId::kDecoder, buffers, &out,
                         add_layer_output, &s) != rbd::Status::kOk) {
      throw std::runtime_error("bias correction: a network failed to run");
    }
  }
  const double n = static_cast<double>(s.frames) * s.per_channel;
  for (double& v : s.sum) v /= n;
  return s.sum;
}

double network_cost(const ModelSpec& spec, const Calibration& cal, int network, const OutputReference& ref) {
  RuntimeModel q(build_int8_model(spec, cal));
  return network == 0 ? int8_encoder_cost(q, ref) : int8_decoder_cost(q, ref);
}

}  // namespace

ModelSpec correct_int8_biases(const ModelSpec& spec, const std::string& f32_model_bytes,
                              const std::vector<std::vector<std::uint8_t>>& images, const Calibration& cal,
                              BiasCorrectionResult* result, bool only_where_cost_falls) {
  if (result == nullptr) throw std::invalid_argument("correct_int8_biases: no result");
  *result = {};
  const OutputReference ref = make_output_reference(f32_model_bytes, images);
  RuntimeModel f32(f32_model_bytes);
  ModelSpec corrected = spec;
  for (int n = 0; n < 2; ++n) {
    if (n == 1 && (!spec.decoder || ref.decoded.empty())) break;
    ModelSpec trial = corrected;
    FloatNetwork& net = n == 0 ? trial.encoder : *trial.decoder;
    const std::vector<TensorShape> shapes = infer_shapes(net);
    std::size_t layers = 0;
    double largest = 0.0;
    for (std::size_t i = 0; i < net.layers.size(); ++i) {
      FloatLayer& l = net.layers[i];
      if (!corrected_type(l.type)) continue;
      // The shift is measured after the layer's activation, where it has one (header).
      const bool activated = i + 1 < net.layers.size() && net.layers[i + 1].type == LayerType::kActivation;
      const auto layer = static_cast<std::uint32_t>(activated ? i + 1 : i);
      const bool float_latent = n == 0 && spec.float_latent && i + 1 == net.layers.size();
      // A dense layer's bias is per output feature, whatever CHW view its output has.
      const TensorShape shape = l.type == LayerType::kDense ? TensorShape{l.out_features, 1, 1} : shapes[i];
      const std::vector<double> want = channel_means(f32, n, layer, shape, cal, true, ref);
      RuntimeModel q(build_int8_model(trial, cal));
      const std::vector<double> got = channel_means(q, n, layer, shape, cal, float_latent, ref);
      if (l.bias.size() != want.size()) throw std::logic_error("bias correction: " + l.name + " has no bias per channel");
      for (std::size_t c = 0; c < want.size(); ++c) {
        const double shift = got[c] - want[c];
        largest = std::max(largest, std::fabs(shift));
        l.bias[c] = static_cast<float>(static_cast<double>(l.bias[c]) - shift);
      }
      ++layers;
    }
    const double before = network_cost(corrected, cal, n, ref);
    const double after = network_cost(trial, cal, n, ref);
    const bool keep = after < before || !only_where_cost_falls;
    (n == 0 ? result->encoder_before : result->decoder_before) = before;
    (n == 0 ? result->encoder_after : result->decoder_after) = after;
    (n == 0 ? result->encoder_kept : result->decoder_kept) = keep;
    if (keep) {
      corrected = trial;
      result->layers_corrected += layers;
      result->largest_shift = std::max(result->largest_shift, largest);
    }
  }
  return corrected;
}

}  // namespace rbd::exporter
