// Writes small valid model files into a directory: seeds for
// fuzz_model_load next to the committed paper-size models. A 4x4x3 image
// and every layer kind (conv with padding, ELU, ReLU, sigmoid, channel
// affine, max-pool, dense, up-sampling; the int8 encoder's float-output
// dense layer), float32 and int8, with and without a decoder: a few hundred
// bytes each, so that mutations reach the verifier's checks quickly.
//
//   make_seed_models OUT_DIR
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "rbd/model.h"
#include "rbd_model_generated.h"

namespace {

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
  bool int8;
  Rng rng{12345u};
  std::vector<Offset<fbs::Layer>> layers;
  const fbs::Quant quant{1.0f / 32.0f, 0};

  std::vector<std::int32_t> multipliers(std::uint32_t n) { return std::vector<std::int32_t>(n, 1 << 30); }
  std::vector<std::uint8_t> shifts(std::uint32_t n, std::uint8_t s) { return std::vector<std::uint8_t>(n, s); }

  void add(const char* name, fbs::LayerParams type, Offset<void> params, fbs::Shape out, bool with_quant = true) {
    layers.push_back(fbs::CreateLayerDirect(fbb, name, type, params, &out, int8 && with_quant ? &quant : nullptr));
  }

  void conv(std::uint32_t in, std::uint32_t out, std::uint32_t k, std::uint32_t pad, fbs::Shape out_shape) {
    const std::uint32_t nw = in * out * k * k;
    Offset<fbs::Conv2d> p;
    if (int8) {
      std::vector<std::int8_t> w(nw);
      for (auto& v : w) v = rng.weight();
      std::vector<std::int32_t> b(out, 100);
      std::vector<float> ws(out, 0.01f);
      auto m = multipliers(out);
      auto s = shifts(out, 40);
      p = fbs::CreateConv2dDirect(fbb, in, out, k, 1, pad, nullptr, nullptr, &w, &b, &ws, &m, &s);
    } else {
      std::vector<float> w(nw);
      for (auto& v : w) v = rng.uniform(-0.5f, 0.5f);
      std::vector<float> b(out, 0.1f);
      p = fbs::CreateConv2dDirect(fbb, in, out, k, 1, pad, &w, &b);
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
      p = fbs::CreateDenseDirect(fbb, in, out, nullptr, nullptr, &w, &b, &ws, float_output ? nullptr : &m,
                                 float_output ? nullptr : &s, float_output ? &dq : nullptr);
    } else {
      std::vector<float> w(in * out);
      for (auto& v : w) v = rng.uniform(-0.5f, 0.5f);
      std::vector<float> b(out, -0.05f);
      p = fbs::CreateDenseDirect(fbb, in, out, &w, &b);
    }
    add("dense", fbs::LayerParams::Dense, p.Union(), out_shape, !float_output);
  }

  void activation(fbs::ActivationKind kind, fbs::Shape shape) {
    std::vector<std::int8_t> table(256);
    for (int i = 0; i < 256; ++i) {
      const int q = i - 128;
      table[static_cast<std::size_t>(i)] = static_cast<std::int8_t>(kind == fbs::ActivationKind::Relu && q < 0 ? 0 : q);
    }
    const auto p = fbs::CreateActivationDirect(fbb, kind, 1.0f, int8 ? &table : nullptr);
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
      p = fbs::CreateChannelAffineDirect(fbb, channels, nullptr, nullptr, &w, &b, &ws, &m, &s);
    } else {
      std::vector<float> sc(channels, 0.9f);
      std::vector<float> off(channels, 0.05f);
      p = fbs::CreateChannelAffineDirect(fbb, channels, &sc, &off);
    }
    add("affine", fbs::LayerParams::ChannelAffine, p.Union(), shape);
  }

  Offset<fbs::Network> network(fbs::Shape in, fbs::Quant in_quant) {
    auto net = fbs::CreateNetworkDirect(fbb, &in, int8 ? &in_quant : nullptr, &layers);
    layers.clear();
    return net;
  }
};

std::vector<std::uint8_t> make_model(bool int8, bool with_decoder) {
  Builder b;
  b.int8 = int8;
  using K = fbs::ActivationKind;
  b.conv(3, 2, 3, 1, fbs::Shape(2, 4, 4));
  b.activation(K::Elu, fbs::Shape(2, 4, 4));
  b.affine(2, fbs::Shape(2, 4, 4));
  const fbs::Shape pooled(2, 2, 2);
  b.layers.push_back(fbs::CreateLayerDirect(b.fbb, "pool", fbs::LayerParams::MaxPool2d,
                                            fbs::CreateMaxPool2d(b.fbb, 2, 2).Union(), &pooled,
                                            int8 ? &b.quant : nullptr));
  b.dense(8, 6, fbs::Shape(6, 1, 1), int8);
  const auto encoder = b.network(fbs::Shape(3, 4, 4), fbs::Quant(1.0f / 255.0f, -128));
  Offset<fbs::Network> decoder = 0;
  if (with_decoder) {
    b.dense(6, 8, fbs::Shape(2, 2, 2), false);
    b.activation(K::Relu, fbs::Shape(2, 2, 2));
    const fbs::Shape up(2, 4, 4);
    b.layers.push_back(fbs::CreateLayerDirect(b.fbb, "up", fbs::LayerParams::Upsample,
                                              fbs::CreateUpsample(b.fbb, 2).Union(), &up, int8 ? &b.quant : nullptr));
    b.conv(2, 3, 1, 0, fbs::Shape(3, 4, 4));
    b.activation(K::Sigmoid, fbs::Shape(3, 4, 4));
    decoder = b.network(fbs::Shape(6, 1, 1), fbs::Quant(1.0f / 127.0f, 0));
  }
  const auto image = fbs::CreateImageSpec(b.fbb, 4, 4, 3, 1.0f / 255.0f, 0.0f);
  const std::vector<float> J = {1.0f, 0.0f, 0.0f, 0.0f, 2.0f, 0.0f, 0.0f, 0.0f, 4.0f};
  const std::vector<float> J_inv = {1.0f, 0.0f, 0.0f, 0.0f, 0.5f, 0.0f, 0.0f, 0.0f, 0.25f};
  const auto dynamics = fbs::CreateDynamicsDirect(b.fbb, &J, &J_inv, 0.05f, 2);
  const auto provenance = fbs::CreateProvenanceDirect(b.fbb, "seed", "none");
  const auto root = fbs::CreateModel(b.fbb, 1, int8 ? fbs::NumberType::Int8 : fbs::NumberType::Float32, image, encoder,
                                     decoder, dynamics, provenance);
  fbs::FinishModelBuffer(b.fbb, root);
  return std::vector<std::uint8_t>(b.fbb.GetBufferPointer(), b.fbb.GetBufferPointer() + b.fbb.GetSize());
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s OUT_DIR\n", argv[0]);
    return 2;
  }
  for (int int8 = 0; int8 < 2; ++int8) {
    for (int dec = 0; dec < 2; ++dec) {
      const std::vector<std::uint8_t> bytes = make_model(int8 != 0, dec != 0);
      // The seeds must verify, or they would only exercise the rejections.
      std::vector<std::uint32_t> aligned((bytes.size() + 3u) / 4u);
      std::memcpy(aligned.data(), bytes.data(), bytes.size());
      rbd::Model model;
      rbd::ModelCheck why;
      if (rbd::load_model(reinterpret_cast<const std::uint8_t*>(aligned.data()), bytes.size(), &model, &why) !=
          rbd::Status::kOk) {
        std::fprintf(stderr, "seed model does not verify: network %d layer %d: %s\n", why.network, why.layer,
                     why.reason);
        return 1;
      }
      const std::string path = std::string(argv[1]) + "/small." + (int8 ? "int8" : "f32") +
                               (dec ? "" : ".nodecoder") + ".rbdm";
      std::FILE* f = std::fopen(path.c_str(), "wb");
      if (f == nullptr || std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size() || std::fclose(f) != 0) {
        std::fprintf(stderr, "cannot write %s\n", path.c_str());
        return 1;
      }
    }
  }
  return 0;
}
