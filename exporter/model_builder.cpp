#include "model_builder.h"

#include <Eigen/LU>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <stdexcept>

#include "rbd/limits.h"
#include "rbd/model.h"
#include "rbd/network.h"
#include "rbd/predictor.h"
#include "rbd/so3.h"
#include "rbd_model_generated.h"

namespace rbd::exporter {
namespace fb = flatbuffers;
namespace {

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument(what); }

std::string layer_label(const FloatLayer& l, std::size_t i) {
  return "layer " + std::to_string(i) + (l.name.empty() ? "" : " (" + l.name + ")");
}

std::string utc_now() {
  const std::time_t t = std::chrono::system_clock::to_time_t(std::chrono::system_clock::now());
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

schema::ActivationKind to_schema(Activation a) { return static_cast<schema::ActivationKind>(static_cast<int>(a)); }

// Everything but the networks, shared by both number types.
struct Common {
  fb::Offset<schema::ImageSpec> image;
  fb::Offset<schema::Dynamics> dynamics;
  fb::Offset<schema::Provenance> provenance;
  fb::Offset<schema::AttitudeNoise> attitude_noise;  // null where the spec has none
};

Common build_common(fb::FlatBufferBuilder& b, const ModelSpec& s, const char* number_type) {
  if (!(s.dt > 0.0) || s.substeps < 1) {
    fail("dt must be positive and substeps >= 1");
  }
  const Eigen::Matrix3d J = 0.5 * (s.J + s.J.transpose());
  const Eigen::Matrix3d J_inv = J.inverse();
  std::vector<float> j(9), j_inv(9);
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) {
      j[static_cast<std::size_t>(3 * r + c)] = static_cast<float>(J(r, c));
      // Symmetrise after rounding so J^-1 is exactly symmetric in float.
      j_inv[static_cast<std::size_t>(3 * r + c)] = static_cast<float>(0.5 * (J_inv(r, c) + J_inv(c, r)));
    }
  }
  if (s.stored_J_inv) {
    j_inv.assign(s.stored_J_inv->begin(), s.stored_J_inv->end());
  }
  Common c;
  c.image = schema::CreateImageSpec(b, s.image_height, s.image_width, s.image_channels, 1.0f / 255.0f, 0.0f);
  c.dynamics = schema::CreateDynamics(b, b.CreateVector(j), b.CreateVector(j_inv), static_cast<float>(s.dt), s.substeps);
  c.provenance = schema::CreateProvenance(
      b, b.CreateString(s.body), b.CreateString(s.dataset), b.CreateString(s.dataset_hash), b.CreateString(s.run),
      b.CreateString(s.checkpoint), b.CreateString(std::string("rbd-export ") + kExporterVersion),
      b.CreateString(utc_now()), b.CreateString(s.notes.empty() ? std::string(number_type) : s.notes));
  if (s.attitude_noise) {
    const AttitudeNoiseSpec& n = *s.attitude_noise;
    if (!(n.measurement_sigma > 0.0f) || !(n.measurement_sigma <= rbd::kMaxMeasurementSigma) || n.residuals == 0) {
      fail("attitude noise: measurement_sigma must be in (0, 1] rad, from at least one residual");
    }
    c.attitude_noise = schema::CreateAttitudeNoise(b, n.measurement_sigma, n.residuals, n.window, n.observed);
  }
  return c;
}

std::string finish(fb::FlatBufferBuilder& b, schema::NumberType type, const Common& c, fb::Offset<schema::Network> enc,
                   fb::Offset<schema::Network> dec) {
  schema::ModelBuilder m(b);
  m.add_format_version(rbd::kModelFormatVersion);
  m.add_number_type(type);
  m.add_image(c.image);
  m.add_encoder(enc);
  if (!dec.IsNull()) {
    m.add_decoder(dec);
  }
  m.add_dynamics(c.dynamics);
  m.add_provenance(c.provenance);
  if (!c.attitude_noise.IsNull()) {
    m.add_attitude_noise(c.attitude_noise);
  }
  schema::FinishModelBuffer(b, m.Finish());
  return std::string(reinterpret_cast<const char*>(b.GetBufferPointer()), b.GetSize());
}

schema::Shape to_schema(const TensorShape& s) { return schema::Shape(s.channels, s.height, s.width); }

// Max-pool and up-sampling: the same table in float32 and int8 models.
fb::Offset<void> rearrangement_params(fb::FlatBufferBuilder& b, const FloatLayer& l, schema::LayerParams* type) {
  if (l.type == LayerType::kMaxPool2d) {
    *type = schema::LayerParams::MaxPool2d;
    return schema::CreateMaxPool2d(b, l.pool_size, l.pool_stride).Union();
  }
  *type = schema::LayerParams::Upsample;
  return schema::CreateUpsample(b, l.factor).Union();
}

fb::Offset<schema::Network> build_f32_network(fb::FlatBufferBuilder& b, const FloatNetwork& net) {
  const std::vector<TensorShape> shapes = infer_shapes(net);
  std::vector<fb::Offset<schema::Layer>> layers;
  for (std::size_t i = 0; i < net.layers.size(); ++i) {
    const FloatLayer& l = net.layers[i];
    schema::LayerParams type = schema::LayerParams::NONE;
    fb::Offset<void> params;
    switch (l.type) {
      case LayerType::kConv2d:
        type = schema::LayerParams::Conv2d;
        params = schema::CreateConv2d(b, l.in_channels, l.out_channels, l.kernel, l.stride, l.padding,
                                      b.CreateVector(l.weights), b.CreateVector(l.bias))
                     .Union();
        break;
      case LayerType::kDense:
        type = schema::LayerParams::Dense;
        params = schema::CreateDense(b, l.in_features, l.out_features, b.CreateVector(l.weights), b.CreateVector(l.bias))
                     .Union();
        break;
      case LayerType::kMaxPool2d:
      case LayerType::kUpsample:
        params = rearrangement_params(b, l, &type);
        break;
      case LayerType::kActivation:
        type = schema::LayerParams::Activation;
        params = schema::CreateActivation(b, to_schema(l.activation), l.alpha).Union();
        break;
      case LayerType::kChannelAffine:
        type = schema::LayerParams::ChannelAffine;
        params = schema::CreateChannelAffine(b, l.in_channels, b.CreateVector(l.weights), b.CreateVector(l.bias)).Union();
        break;
    }
    const schema::Shape out = to_schema(shapes[i]);
    layers.push_back(schema::CreateLayer(b, b.CreateString(l.name), type, params, &out, nullptr));
  }
  const schema::Shape in = to_schema(net.input);
  return schema::CreateNetwork(b, &in, nullptr, b.CreateVector(layers));
}

struct QuantLinear {
  std::vector<std::int8_t> weights;
  std::vector<std::int32_t> bias, multiplier;
  std::vector<std::uint8_t> shift;
  std::vector<float> weight_scale;
};

QuantLinear quantize_linear(const FloatLayer& l, std::uint32_t out, QuantParams in, QuantParams o, const std::string& label) {
  QuantLinear q;
  const std::size_t per_out = l.weights.size() / out;
  for (std::uint32_t c = 0; c < out; ++c) {
    double max_abs = 0.0;
    for (std::size_t k = 0; k < per_out; ++k) {
      max_abs = std::max(max_abs, std::fabs(static_cast<double>(l.weights[c * per_out + k])));
    }
    const double s_w = max_abs > 0.0 ? max_abs / 127.0 : 1.0;
    for (std::size_t k = 0; k < per_out; ++k) {
      const long v = std::lround(static_cast<double>(l.weights[c * per_out + k]) / s_w);
      q.weights.push_back(static_cast<std::int8_t>(std::clamp(v, -127L, 127L)));
    }
    const double bias_scale = static_cast<double>(in.scale) * s_w;
    const double b = std::round(static_cast<double>(l.bias[c]) / bias_scale);
    if (std::fabs(b) > 1e9) {
      fail(label + ": bias too large for int32 at this scale");
    }
    q.bias.push_back(static_cast<std::int32_t>(b));
    std::int32_t m = 0;
    std::uint32_t s = 0;
    quantize_multiplier(bias_scale / static_cast<double>(o.scale), &m, &s);
    q.multiplier.push_back(m);
    q.shift.push_back(static_cast<std::uint8_t>(s));
    q.weight_scale.push_back(static_cast<float>(s_w));
  }
  return q;
}

// float_output_last: the last layer (a dense layer) outputs float32 from its
// int32 accumulators instead of int8 (the encoder's latent 6-vector).
fb::Offset<schema::Network> build_int8_network(fb::FlatBufferBuilder& b, const FloatNetwork& net,
                                               const std::vector<Range>& ranges, QuantParams input_quant,
                                               bool float_output_last) {
  const std::vector<TensorShape> shapes = infer_shapes(net);
  if (ranges.size() != net.layers.size() + 1) {
    fail("calibration does not match the network (" + std::to_string(ranges.size()) + " ranges for " +
         std::to_string(net.layers.size()) + " layers)");
  }
  std::vector<fb::Offset<schema::Layer>> layers;
  QuantParams current = input_quant;
  for (std::size_t i = 0; i < net.layers.size(); ++i) {
    const FloatLayer& l = net.layers[i];
    const std::string label = layer_label(l, i);
    schema::LayerParams type = schema::LayerParams::NONE;
    fb::Offset<void> params;
    QuantParams out = current;
    switch (l.type) {
      case LayerType::kConv2d: {
        out = choose_quant(ranges[i + 1]);
        const QuantLinear q = quantize_linear(l, l.out_channels, current, out, label);
        type = schema::LayerParams::Conv2d;
        params = schema::CreateConv2d(b, l.in_channels, l.out_channels, l.kernel, l.stride, l.padding, 0, 0,
                                      b.CreateVector(q.weights), b.CreateVector(q.bias), b.CreateVector(q.weight_scale),
                                      b.CreateVector(q.multiplier), b.CreateVector(q.shift))
                     .Union();
        break;
      }
      case LayerType::kDense: {
        out = choose_quant(ranges[i + 1]);
        const QuantLinear q = quantize_linear(l, l.out_features, current, out, label);
        type = schema::LayerParams::Dense;
        if (float_output_last && i + 1 == net.layers.size()) {
          std::vector<float> dequant;
          for (float s_w : q.weight_scale) {
            dequant.push_back(static_cast<float>(static_cast<double>(current.scale) * static_cast<double>(s_w)));
          }
          params = schema::CreateDense(b, l.in_features, l.out_features, 0, 0, b.CreateVector(q.weights),
                                       b.CreateVector(q.bias), b.CreateVector(q.weight_scale), 0, 0,
                                       b.CreateVector(dequant))
                       .Union();
          const schema::Shape shape = to_schema(shapes[i]);
          layers.push_back(schema::CreateLayer(b, b.CreateString(l.name), type, params, &shape, nullptr));
          continue;
        }
        params = schema::CreateDense(b, l.in_features, l.out_features, 0, 0, b.CreateVector(q.weights),
                                     b.CreateVector(q.bias), b.CreateVector(q.weight_scale),
                                     b.CreateVector(q.multiplier), b.CreateVector(q.shift))
                     .Union();
        break;
      }
      case LayerType::kMaxPool2d:
      case LayerType::kUpsample:
        params = rearrangement_params(b, l, &type);
        break;
      case LayerType::kActivation: {
        out = choose_quant(ranges[i + 1]);
        // The non-linearity as a table: output q for every input q.
        std::vector<std::int8_t> table(256);
        for (int k = 0; k < 256; ++k) {
          const double x = static_cast<double>(current.scale) * ((k - 128) - current.zero_point);
          const double y = activation_value(l.activation, l.alpha, x);
          const long q = std::lround(y / static_cast<double>(out.scale)) + out.zero_point;
          table[static_cast<std::size_t>(k)] = static_cast<std::int8_t>(std::clamp(q, -128L, 127L));
        }
        type = schema::LayerParams::Activation;
        params = schema::CreateActivation(b, to_schema(l.activation), l.alpha, b.CreateVector(table)).Union();
        break;
      }
      case LayerType::kChannelAffine: {
        out = choose_quant(ranges[i + 1]);
        const QuantLinear q = quantize_linear(l, l.in_channels, current, out, label);
        type = schema::LayerParams::ChannelAffine;
        params = schema::CreateChannelAffine(b, l.in_channels, 0, 0, b.CreateVector(q.weights), b.CreateVector(q.bias),
                                             b.CreateVector(q.weight_scale), b.CreateVector(q.multiplier),
                                             b.CreateVector(q.shift))
                     .Union();
        break;
      }
    }
    const schema::Shape shape = to_schema(shapes[i]);
    const schema::Quant quant(out.scale, out.zero_point);
    layers.push_back(schema::CreateLayer(b, b.CreateString(l.name), type, params, &shape, &quant));
    current = out;
  }
  const schema::Shape in = to_schema(net.input);
  const schema::Quant in_q(input_quant.scale, input_quant.zero_point);
  return schema::CreateNetwork(b, &in, &in_q, b.CreateVector(layers));
}

}  // namespace

void Range::add(double v) {
  if (!seen) {
    min = max = v;
    seen = true;
  } else {
    min = std::min(min, v);
    max = std::max(max, v);
  }
}

std::vector<TensorShape> infer_shapes(const FloatNetwork& net) {
  std::vector<TensorShape> shapes;
  TensorShape s = net.input;
  if (s.elements() == 0) {
    fail("network input shape is empty");
  }
  for (std::size_t i = 0; i < net.layers.size(); ++i) {
    const FloatLayer& l = net.layers[i];
    const std::string label = layer_label(l, i);
    switch (l.type) {
      case LayerType::kConv2d: {
        if (l.in_channels != s.channels) {
          fail(label + ": conv expects " + std::to_string(l.in_channels) + " channels, input has " +
               std::to_string(s.channels));
        }
        const std::uint32_t ph = s.height + 2 * l.padding;
        const std::uint32_t pw = s.width + 2 * l.padding;
        if (l.kernel < 1 || l.stride < 1 || ph < l.kernel || pw < l.kernel) {
          fail(label + ": bad conv geometry");
        }
        if (l.weights.size() != static_cast<std::size_t>(l.out_channels) * l.in_channels * l.kernel * l.kernel ||
            l.bias.size() != l.out_channels) {
          fail(label + ": conv weight or bias size mismatch");
        }
        s = {l.out_channels, (ph - l.kernel) / l.stride + 1, (pw - l.kernel) / l.stride + 1};
        break;
      }
      case LayerType::kDense:
        if (l.in_features != s.elements()) {
          fail(label + ": dense expects " + std::to_string(l.in_features) + " inputs, tensor has " +
               std::to_string(s.elements()));
        }
        if (l.weights.size() != static_cast<std::size_t>(l.in_features) * l.out_features ||
            l.bias.size() != l.out_features) {
          fail(label + ": dense weight or bias size mismatch");
        }
        s = l.output_view ? *l.output_view : TensorShape{l.out_features, 1, 1};
        if (s.elements() != l.out_features) {
          fail(label + ": dense output view has the wrong size");
        }
        break;
      case LayerType::kMaxPool2d:
        if (l.pool_size < 1 || l.pool_stride < 1 || s.height < l.pool_size || s.width < l.pool_size) {
          fail(label + ": bad max-pool geometry");
        }
        s = {s.channels, (s.height - l.pool_size) / l.pool_stride + 1, (s.width - l.pool_size) / l.pool_stride + 1};
        break;
      case LayerType::kUpsample:
        s = {s.channels, s.height * l.factor, s.width * l.factor};
        break;
      case LayerType::kActivation:
        break;
      case LayerType::kChannelAffine:
        if (l.in_channels != s.channels || l.weights.size() != s.channels || l.bias.size() != s.channels) {
          fail(label + ": channel affine size mismatch");
        }
        break;
    }
    shapes.push_back(s);
  }
  return shapes;
}

void fold_batchnorm_into_next(const BatchNorm& bn, std::uint32_t spatial, FloatLayer* next) {
  const std::size_t channels = bn.gamma.size();
  if (bn.beta.size() != channels || bn.mean.size() != channels || bn.var.size() != channels) {
    fail("batch-norm parameter sizes differ");
  }
  std::vector<double> s(channels), t(channels);
  for (std::size_t c = 0; c < channels; ++c) {
    s[c] = bn.gamma[c] / std::sqrt(bn.var[c] + bn.eps);
    t[c] = bn.beta[c] - bn.mean[c] * s[c];
  }
  if (next->type == LayerType::kConv2d) {
    if (next->padding != 0) {
      fail("cannot fold batch-norm into a padded convolution (its zero padding would not be normalised)");
    }
    if (next->in_channels != channels) {
      fail("batch-norm channels differ from the next convolution's inputs");
    }
    const std::size_t kk = static_cast<std::size_t>(next->kernel) * next->kernel;
    for (std::uint32_t o = 0; o < next->out_channels; ++o) {
      double shift = 0.0;
      for (std::size_t c = 0; c < channels; ++c) {
        for (std::size_t k = 0; k < kk; ++k) {
          float& w = next->weights[(o * channels + c) * kk + k];
          shift += static_cast<double>(w) * t[c];
          w = static_cast<float>(static_cast<double>(w) * s[c]);
        }
      }
      next->bias[o] = static_cast<float>(static_cast<double>(next->bias[o]) + shift);
    }
  } else if (next->type == LayerType::kDense) {
    if (static_cast<std::size_t>(next->in_features) != channels * spatial) {
      fail("batch-norm size differs from the next dense layer's inputs");
    }
    for (std::uint32_t o = 0; o < next->out_features; ++o) {
      double shift = 0.0;
      for (std::size_t i = 0; i < next->in_features; ++i) {
        const std::size_t c = i / spatial;
        float& w = next->weights[o * next->in_features + i];
        shift += static_cast<double>(w) * t[c];
        w = static_cast<float>(static_cast<double>(w) * s[c]);
      }
      next->bias[o] = static_cast<float>(static_cast<double>(next->bias[o]) + shift);
    }
  } else {
    fail("batch-norm can only be folded into a following convolution or dense layer");
  }
}

FloatLayer batchnorm_as_affine(const BatchNorm& bn, const std::string& name) {
  FloatLayer l;
  l.type = LayerType::kChannelAffine;
  l.name = name;
  l.in_channels = static_cast<std::uint32_t>(bn.gamma.size());
  for (std::size_t c = 0; c < bn.gamma.size(); ++c) {
    const double s = bn.gamma[c] / std::sqrt(bn.var[c] + bn.eps);
    l.weights.push_back(static_cast<float>(s));
    l.bias.push_back(static_cast<float>(bn.beta[c] - bn.mean[c] * s));
  }
  return l;
}

QuantParams choose_quant(const Range& r) {
  if (!r.seen) {
    fail("calibration saw no values for a tensor");
  }
  const double lo = std::min(r.min, 0.0);
  const double hi = std::max(r.max, 0.0);
  const double scale = hi > lo ? (hi - lo) / 255.0 : 1.0 / 255.0;
  const long zp = std::lround(-128.0 - lo / scale);
  return {static_cast<float>(scale), static_cast<std::int32_t>(std::clamp(zp, -128L, 127L))};
}

void quantize_multiplier(double m, std::int32_t* multiplier, std::uint32_t* shift) {
  if (!(m > 0.0) || !std::isfinite(m)) {
    fail("requantisation multiplier must be positive and finite");
  }
  int e = 0;
  const double mant = std::frexp(m, &e);  // m = mant 2^e, mant in [0.5, 1)
  std::int64_t M = std::llround(mant * 2147483648.0);
  if (M == (static_cast<std::int64_t>(1) << 31)) {
    M /= 2;
    ++e;
  }
  const int s = 31 - e;
  if (s < 1 || s > 62) {
    fail("requantisation scale " + std::to_string(m) + " is outside what int8 arithmetic represents");
  }
  *multiplier = static_cast<std::int32_t>(M);
  *shift = static_cast<std::uint32_t>(s);
}

std::string build_f32_model(const ModelSpec& spec) {
  fb::FlatBufferBuilder b(1 << 16);
  const Common c = build_common(b, spec, "float32");
  const auto enc = build_f32_network(b, spec.encoder);
  const auto dec = spec.decoder ? build_f32_network(b, *spec.decoder) : fb::Offset<schema::Network>();
  return finish(b, schema::NumberType::Float32, c, enc, dec);
}

std::string build_int8_model(const ModelSpec& spec, const Calibration& cal) {
  fb::FlatBufferBuilder b(1 << 16);
  const Common c = build_common(b, spec, "int8");
  const auto enc = build_int8_network(b, spec.encoder, cal.encoder, {1.0f / 255.0f, -128}, spec.float_latent);
  fb::Offset<schema::Network> dec;
  if (spec.decoder) {
    dec = build_int8_network(b, *spec.decoder, cal.decoder, choose_quant(cal.decoder.at(0)), false);
  }
  return finish(b, schema::NumberType::Int8, c, enc, dec);
}

namespace {

// Where a calibration pass sends each tensor's values: network (0 encoder,
// 1 decoder), tensor index ([0] input, [i + 1] layer i), values.
using TensorSink = std::function<void(int, std::size_t, const float*, std::size_t)>;

struct LoadedFloatModel {
  std::vector<std::uint32_t> bytes;  // the runtime reads from a 4-byte aligned buffer
  rbd::Model model{};
  explicit LoadedFloatModel(const std::string& f32_model_bytes) : bytes((f32_model_bytes.size() + 3) / 4) {
    std::memcpy(bytes.data(), f32_model_bytes.data(), f32_model_bytes.size());
    rbd::ModelCheck why{};
    if (rbd::load_model(reinterpret_cast<const std::uint8_t*>(bytes.data()), f32_model_bytes.size(), &model, &why) !=
        rbd::Status::kOk) {
      throw std::runtime_error(std::string("calibration: the float model does not load: ") + why.reason);
    }
    if (model.number_type != rbd::NumberType::kFloat32) {
      throw std::runtime_error("calibration needs the float32 model");
    }
  }
};

struct SinkContext {
  const TensorSink* sink;
  int network;
};
void forward_layer(void* ctx, std::uint32_t layer, const void* output, std::uint32_t n) {
  const auto* c = static_cast<const SinkContext*>(ctx);
  (*c->sink)(c->network, layer + 1, static_cast<const float*>(output), n);
}

// Runs the float model over the images and sends every tensor to the sink;
// returns the number of frames the decoder also saw.
std::size_t calibration_pass(const rbd::Model& model, const std::vector<std::vector<std::uint8_t>>& images,
                             const TensorSink& sink) {
  std::vector<std::uint32_t> arena((rbd::required_arena_bytes(model) + 3) / 4 + 1);
  // Buffer 1 starts right after the largest buffer-0 tensor (in floats).
  const std::size_t second =
      std::max(model.encoder.buffer_elements[0], model.has_decoder ? model.decoder.buffer_elements[0] : 0u);
  float* buf0 = reinterpret_cast<float*>(arena.data());
  float* buf1 = reinterpret_cast<float*>(arena.data() + second);
  void* const buffers[2] = {buf0, buf1};
  const std::size_t pixels = static_cast<std::size_t>(model.image_height) * model.image_width;
  const std::uint32_t C = model.image_channels;
  std::size_t frames = 0;
  for (const std::vector<std::uint8_t>& img : images) {
    if (img.size() != pixels * C) {
      throw std::runtime_error("calibration image has the wrong size");
    }
    for (std::uint32_t c = 0; c < C; ++c) {
      for (std::size_t p = 0; p < pixels; ++p) {
        buf0[c * pixels + p] = static_cast<float>(img[p * C + c]) * (1.0f / 255.0f);
      }
    }
    sink(0, 0, buf0, C * pixels);
    SinkContext enc{&sink, 0};
    const void* out = nullptr;
    if (rbd::run_network(model, rbd::NetworkId::kEncoder, buffers, &out, forward_layer, &enc) != rbd::Status::kOk) {
      throw std::runtime_error("calibration: encoder failed");
    }
    if (model.has_decoder) {
      float z[6];
      std::memcpy(z, out, sizeof z);
      rbd::Mat3 R{};
      if (rbd::s2s2_to_rotation(z, &R) != rbd::Status::kOk) {
        continue;  // a degenerate encoding gives no decoder input
      }
      const float x[6] = {R.m[0][0], R.m[1][0], R.m[2][0], R.m[0][1], R.m[1][1], R.m[2][1]};
      std::memcpy(buf0, x, sizeof x);
      sink(1, 0, buf0, 6);
      SinkContext dec{&sink, 1};
      if (rbd::run_network(model, rbd::NetworkId::kDecoder, buffers, &out, forward_layer, &dec) != rbd::Status::kOk) {
        throw std::runtime_error("calibration: decoder failed");
      }
    }
    ++frames;
  }
  return frames;
}

// What follows tensor t (the output of layer t - 1) of a network of the
// float model: the activation of layer t, if that is one.
Transfer transfer_after(const schema::Network* net, std::size_t t) {
  Transfer f;
  if (net == nullptr || t >= net->layers()->size()) return f;
  const schema::Activation* a = net->layers()->Get(static_cast<fb::uoffset_t>(t))->params_as_Activation();
  if (a == nullptr) return f;
  f.alpha = static_cast<double>(a->alpha());
  switch (a->kind()) {
    case schema::ActivationKind::Elu: f.kind = Transfer::Kind::kElu; break;
    case schema::ActivationKind::Relu: f.kind = Transfer::Kind::kRelu; break;
    case schema::ActivationKind::Sigmoid: f.kind = Transfer::Kind::kSigmoid; break;
    default: break;
  }
  return f;
}

// Second pass for the histogram methods: each range becomes the clip the
// method chooses over a histogram spanning the first pass's [min, max].
void narrow_ranges(const rbd::Model& model, const std::vector<std::vector<std::uint8_t>>& images,
                   const CalibrationOptions& options, Calibration* cal) {
  std::vector<Histogram> hist[2];
  for (int n = 0; n < 2; ++n) {
    for (const Range& r : n == 0 ? cal->encoder : cal->decoder) {
      hist[n].emplace_back(r.seen ? r.min : 0.0, r.seen ? r.max : 0.0, options.bins);
    }
  }
  calibration_pass(model, images, [&](int n, std::size_t t, const float* y, std::size_t count) {
    for (std::size_t i = 0; i < count; ++i) hist[n][t].add(static_cast<double>(y[i]));
  });
  const auto* root = static_cast<const schema::Model*>(model.root);
  for (int n = 0; n < 2; ++n) {
    std::vector<Range>& ranges = n == 0 ? cal->encoder : cal->decoder;
    const schema::Network* net = n == 0 ? root->encoder() : root->decoder();
    // The encoder's input is the image (fixed scale 1/255), and the decoder's
    // input is a rotation's columns: both keep their whole range.
    for (std::size_t t = 1; t < ranges.size(); ++t) {
      if (!ranges[t].seen) continue;
      const ClipRange c = choose_clip(hist[n][t], options, transfer_after(net, t));
      ranges[t].min = c.min;
      ranges[t].max = c.max;
    }
  }
}

}  // namespace

Calibration calibrate(const std::string& f32_model_bytes, const std::vector<std::vector<std::uint8_t>>& images,
                      const CalibrationOptions& options) {
  const LoadedFloatModel f(f32_model_bytes);
  Calibration cal;
  cal.encoder.resize(f.model.encoder.layer_count + 1);
  cal.decoder.resize(f.model.has_decoder ? f.model.decoder.layer_count + 1 : 0);
  cal.frames = calibration_pass(f.model, images, [&](int n, std::size_t t, const float* y, std::size_t count) {
    Range& r = (n == 0 ? cal.encoder : cal.decoder)[t];
    for (std::size_t i = 0; i < count; ++i) r.add(static_cast<double>(y[i]));
  });
  if (options.method != CalibrationMethod::kMinMax) {
    narrow_ranges(f.model, images, options, &cal);
  }
  return cal;
}

}  // namespace rbd::exporter
