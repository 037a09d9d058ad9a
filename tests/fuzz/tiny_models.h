// Tiny valid model files in the runtime's schema (runtime/schema/rbd_model.fbs),
// built with FlatBuffers' builder: seeds of the model harnesses
// (make_seed_models.cpp writes them at build time) and the fixed models of
// fuzz_predict, which builds them at start-up. Each network runs in a few
// microseconds, so a fuzzer tries thousands of inputs per second.
//
// Two geometries, float32 and int8, with and without a decoder:
//   kSmall: a 4x4x3 image; conv 3x3 pad 1, ELU, channel affine, max-pool,
//           dense (the int8 encoder's float-output dense layer); decoder
//           dense, ReLU, up-sampling, conv 1x1, sigmoid.
//   kMini:  an 8x8x3 image, the paper's architecture in miniature: conv 3x3,
//           ELU, max-pool, conv 3x3 stride 2 pad 1, ReLU, dense; decoder
//           dense, ELU, up-sampling, conv 3x3 pad 1, ELU, channel affine,
//           up-sampling, conv 5x5 pad 2, sigmoid.
// The weights are pseudo-random (a fixed LCG), the same bytes every build.
//
// A Variant makes one defect at build time, for seeds that reach the
// verifier's checks of lengths and structure: the k-th parameter vector
// (in build order) left out or one element short, a float-output dense
// layer in the int8 decoder, an empty decoder, extra identity layers in the
// encoder (kSmall; 64 in all is the limit); or, still valid, a kSmall
// encoder twice as wide (its buffers larger than the decoder's).
#pragma once

#include <cstdint>
#include <vector>

#include "rbd_model_generated.h"

namespace rbd_fuzz {

enum class Geometry { kSmall, kMini };

struct Variant {
  int vector = -1;     // index of the parameter vector to damage, -1 for none
  bool omit = false;   // leave it out (else: one element short)
  bool decoder_float_output = false;
  bool empty_decoder = false;
  int extra_layers = 0;
  bool wide_encoder = false;
};

namespace tiny_detail {

namespace fbs = rbd::schema;
using flatbuffers::FlatBufferBuilder;
using flatbuffers::Offset;

struct Rng {
  std::uint32_t x;
  std::uint32_t next() {
    x = x * 1664525u + 1013904223u;
    return x >> 8;
  }
  float uniform(float lo, float hi) { return lo + (hi - lo) * static_cast<float>(next() % 65536u) / 65535.0f; }
  std::int8_t weight() { return static_cast<std::int8_t>(static_cast<int>(next() % 255u) - 127); }
};

struct Builder {
  FlatBufferBuilder fbb;
  bool int8 = false;
  Variant variant;
  int vectors = 0;  // parameter vectors built so far
  Rng rng{12345u};

  // Every scalar field is stored, defaults too, so that a seed can be
  // changed in place (make_seed_models.cpp).
  Builder() { fbb.ForceDefaults(true); }
  std::vector<Offset<fbs::Layer>> layers;
  const fbs::Quant quant{1.0f / 32.0f, 0};

  // Every parameter vector goes through here, so that a Variant can damage
  // it (a required one is never left out: the builder would refuse).
  template <typename T>
  const std::vector<T>* param(std::vector<T>& v, bool required = false) {
    if (vectors++ != variant.vector) {
      return &v;
    }
    if (variant.omit) {
      return required ? &v : nullptr;
    }
    v.pop_back();
    return &v;
  }

  std::vector<std::int32_t> multipliers(std::uint32_t n) { return std::vector<std::int32_t>(n, 1 << 30); }
  std::vector<std::uint8_t> shifts(std::uint32_t n, std::uint8_t s) { return std::vector<std::uint8_t>(n, s); }

  void add(const char* name, fbs::LayerParams type, Offset<void> params, fbs::Shape out, bool with_quant = true) {
    layers.push_back(fbs::CreateLayerDirect(fbb, name, type, params, &out, int8 && with_quant ? &quant : nullptr));
  }

  void conv(std::uint32_t in, std::uint32_t out, std::uint32_t k, std::uint32_t stride, std::uint32_t pad,
            fbs::Shape out_shape) {
    const std::uint32_t nw = in * out * k * k;
    Offset<fbs::Conv2d> p;
    if (int8) {
      std::vector<std::int8_t> w(nw);
      for (auto& v : w) v = rng.weight();
      std::vector<std::int32_t> b(out, 100);
      std::vector<float> ws(out, 0.01f);
      auto m = multipliers(out);
      auto s = shifts(out, 40);
      p = fbs::CreateConv2dDirect(fbb, in, out, k, stride, pad, nullptr, nullptr, param(w), param(b), param(ws),
                                  param(m), param(s));
    } else {
      std::vector<float> w(nw);
      for (auto& v : w) v = rng.uniform(-0.5f, 0.5f);
      std::vector<float> b(out, 0.1f);
      p = fbs::CreateConv2dDirect(fbb, in, out, k, stride, pad, param(w), param(b));
    }
    add("conv", fbs::LayerParams::Conv2d, p.Union(), out_shape);
  }

  void dense(std::uint32_t in, std::uint32_t out, fbs::Shape out_shape, bool float_output) {
    Offset<fbs::Dense> p;
    if (int8) {
      std::vector<std::int8_t> w(in * out);
      for (auto& v : w) v = rng.weight();
      std::vector<std::int32_t> b(out, -50);
      std::vector<float> ws(out, 0.01f);
      auto m = multipliers(out);
      auto s = shifts(out, 38);
      std::vector<float> dq(out, 1.0f / 4096.0f);
      p = fbs::CreateDenseDirect(fbb, in, out, nullptr, nullptr, param(w), param(b), param(ws),
                                 float_output ? nullptr : param(m), float_output ? nullptr : param(s),
                                 float_output ? param(dq) : nullptr);
    } else {
      std::vector<float> w(in * out);
      for (auto& v : w) v = rng.uniform(-0.5f, 0.5f);
      std::vector<float> b(out, -0.05f);
      p = fbs::CreateDenseDirect(fbb, in, out, param(w), param(b));
    }
    add("dense", fbs::LayerParams::Dense, p.Union(), out_shape, !float_output);
  }

  void activation(fbs::ActivationKind kind, fbs::Shape shape) {
    std::vector<std::int8_t> table(256);
    for (int i = 0; i < 256; ++i) {
      const int q = i - 128;
      table[static_cast<std::size_t>(i)] = static_cast<std::int8_t>(kind == fbs::ActivationKind::Relu && q < 0 ? 0 : q);
    }
    const auto p = fbs::CreateActivationDirect(fbb, kind, 1.0f, int8 ? param(table) : nullptr);
    add("act", fbs::LayerParams::Activation, p.Union(), shape);
  }

  void affine(std::uint32_t channels, fbs::Shape shape) {
    Offset<fbs::ChannelAffine> p;
    if (int8) {
      std::vector<std::int8_t> w(channels, 90);
      std::vector<std::int32_t> b(channels, 7);
      std::vector<float> ws(channels, 0.01f);
      auto m = multipliers(channels);
      auto s = shifts(channels, 37);
      p = fbs::CreateChannelAffineDirect(fbb, channels, nullptr, nullptr, param(w), param(b), param(ws), param(m),
                                         param(s));
    } else {
      std::vector<float> sc(channels, 0.9f);
      std::vector<float> off(channels, 0.05f);
      p = fbs::CreateChannelAffineDirect(fbb, channels, param(sc), param(off));
    }
    add("affine", fbs::LayerParams::ChannelAffine, p.Union(), shape);
  }

  void pool(std::uint32_t size, fbs::Shape shape) {
    layers.push_back(fbs::CreateLayerDirect(fbb, "pool", fbs::LayerParams::MaxPool2d,
                                            fbs::CreateMaxPool2d(fbb, size, size).Union(), &shape,
                                            int8 ? &quant : nullptr));
  }

  void upsample(std::uint32_t factor, fbs::Shape shape) {
    layers.push_back(fbs::CreateLayerDirect(fbb, "up", fbs::LayerParams::Upsample,
                                            fbs::CreateUpsample(fbb, factor).Union(), &shape, int8 ? &quant : nullptr));
  }

  Offset<fbs::Network> network(fbs::Shape in, fbs::Quant in_quant) {
    auto net = fbs::CreateNetworkDirect(fbb, &in, int8 ? &in_quant : nullptr, &layers);
    layers.clear();
    return net;
  }
};

using K = fbs::ActivationKind;
using S = fbs::Shape;

inline Offset<fbs::Network> small_encoder(Builder& b) {
  const std::uint32_t c = b.variant.wide_encoder ? 4u : 2u;
  b.conv(3, c, 3, 1, 1, S(c, 4, 4));
  b.activation(K::Elu, S(c, 4, 4));
  b.affine(c, S(c, 4, 4));
  b.pool(2, S(c, 2, 2));
  for (int i = 0; i < b.variant.extra_layers; ++i) {
    b.activation(K::Identity, S(c, 2, 2));
  }
  b.dense(4 * c, 6, S(6, 1, 1), b.int8);
  return b.network(S(3, 4, 4), fbs::Quant(1.0f / 255.0f, -128));
}

inline Offset<fbs::Network> small_decoder(Builder& b) {
  if (b.variant.empty_decoder) {
    return b.network(S(6, 1, 1), fbs::Quant(1.0f / 127.0f, 0));
  }
  b.dense(6, 8, S(2, 2, 2), b.variant.decoder_float_output);
  b.activation(K::Relu, S(2, 2, 2));
  b.upsample(2, S(2, 4, 4));
  b.conv(2, 3, 1, 1, 0, S(3, 4, 4));
  b.activation(K::Sigmoid, S(3, 4, 4));
  return b.network(S(6, 1, 1), fbs::Quant(1.0f / 127.0f, 0));
}

inline Offset<fbs::Network> mini_encoder(Builder& b) {
  b.conv(3, 4, 3, 1, 0, S(4, 6, 6));
  b.activation(K::Elu, S(4, 6, 6));
  b.pool(2, S(4, 3, 3));
  b.conv(4, 4, 3, 2, 1, S(4, 2, 2));
  b.activation(K::Relu, S(4, 2, 2));
  b.dense(16, 6, S(6, 1, 1), b.int8);
  return b.network(S(3, 8, 8), fbs::Quant(1.0f / 255.0f, -128));
}

inline Offset<fbs::Network> mini_decoder(Builder& b) {
  b.dense(6, 16, S(4, 2, 2), false);
  b.activation(K::Elu, S(4, 2, 2));
  b.upsample(2, S(4, 4, 4));
  b.conv(4, 4, 3, 1, 1, S(4, 4, 4));
  b.activation(K::Elu, S(4, 4, 4));
  b.affine(4, S(4, 4, 4));
  b.upsample(2, S(4, 8, 8));
  b.conv(4, 3, 5, 1, 2, S(3, 8, 8));
  b.activation(K::Sigmoid, S(3, 8, 8));
  return b.network(S(6, 1, 1), fbs::Quant(1.0f / 127.0f, 0));
}

}  // namespace tiny_detail

// The bytes of one tiny model; without a Variant every one of them passes
// rbd::load_model. *vectors (if given) receives the number of parameter
// vectors, the range of Variant::vector.
inline std::vector<std::uint8_t> make_tiny_model(Geometry geometry, bool int8, bool with_decoder,
                                                 const Variant& variant = {}, int* vectors = nullptr) {
  namespace fbs = rbd::schema;
  using tiny_detail::Builder;
  Builder b;
  b.int8 = int8;
  b.variant = variant;
  const bool small = geometry == Geometry::kSmall;
  const auto encoder = small ? tiny_detail::small_encoder(b) : tiny_detail::mini_encoder(b);
  flatbuffers::Offset<fbs::Network> decoder = 0;
  if (with_decoder) {
    decoder = small ? tiny_detail::small_decoder(b) : tiny_detail::mini_decoder(b);
  }
  const std::uint32_t side = small ? 4u : 8u;
  const auto image = fbs::CreateImageSpec(b.fbb, side, side, 3, 1.0f / 255.0f, 0.0f);
  std::vector<float> J = {1.0f, 0.0f, 0.0f, 0.0f, 2.0f, 0.0f, 0.0f, 0.0f, 4.0f};
  std::vector<float> J_inv = {1.0f, 0.0f, 0.0f, 0.0f, 0.5f, 0.0f, 0.0f, 0.0f, 0.25f};
  if (!small) {
    J = {1.0f, 0.0f, 0.0f, 0.0f, 1.25f, 0.0f, 0.0f, 0.0f, 2.5f};
    J_inv = {1.0f, 0.0f, 0.0f, 0.0f, 0.8f, 0.0f, 0.0f, 0.0f, 0.4f};
  }
  const std::vector<float>* J_param = b.param(J, true);
  const std::vector<float>* J_inv_param = b.param(J_inv, true);
  const auto dynamics = fbs::CreateDynamicsDirect(b.fbb, J_param, J_inv_param, small ? 0.05f : 0.01f, small ? 2u : 1u);
  const auto provenance = fbs::CreateProvenanceDirect(b.fbb, "seed", "none");
  const auto root = fbs::CreateModel(b.fbb, 1, int8 ? fbs::NumberType::Int8 : fbs::NumberType::Float32, image, encoder,
                                     decoder, dynamics, provenance);
  fbs::FinishModelBuffer(b.fbb, root);
  if (vectors != nullptr) {
    *vectors = b.vectors;
  }
  return std::vector<std::uint8_t>(b.fbb.GetBufferPointer(), b.fbb.GetBufferPointer() + b.fbb.GetSize());
}

}  // namespace rbd_fuzz
