// Synthetic models of the real architecture (the paper's encoder, a
// decoder of the same size class) with pseudo-random weights generated from
// integer arithmetic only, so the weights are the same bits on every
// platform. Used by the model, predictor and golden tests until trained
// models exist.
#pragma once

#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "model_builder.h"

namespace rbd_test {

class WeightStream {
 public:
  explicit WeightStream(std::uint64_t seed) : state_(seed * 6364136223846793005ull + 1442695040888963407ull) {}
  // Uniform in [-bound, bound) from the top 24 bits of a 64-bit LCG.
  float next(float bound) {
    state_ = state_ * 6364136223846793005ull + 1442695040888963407ull;
    const auto top = static_cast<std::int32_t>(state_ >> 40);  // [0, 2^24)
    return bound * (static_cast<float>(top - (1 << 23)) / static_cast<float>(1 << 23));
  }

 private:
  std::uint64_t state_;
};

inline rbd::exporter::FloatLayer conv(WeightStream& w, std::uint32_t in, std::uint32_t out, std::uint32_t k,
                                      std::uint32_t pad, const char* name) {
  rbd::exporter::FloatLayer l;
  l.type = rbd::exporter::LayerType::kConv2d;
  l.name = name;
  l.in_channels = in;
  l.out_channels = out;
  l.kernel = k;
  l.padding = pad;
  const float bound = 1.7f / static_cast<float>(k) / std::sqrt(static_cast<float>(in));
  for (std::uint32_t i = 0; i < out * in * k * k; ++i) {
    l.weights.push_back(w.next(bound));
  }
  for (std::uint32_t i = 0; i < out; ++i) {
    l.bias.push_back(w.next(0.1f));
  }
  return l;
}

inline rbd::exporter::FloatLayer dense(WeightStream& w, std::uint32_t in, std::uint32_t out, const char* name) {
  rbd::exporter::FloatLayer l;
  l.type = rbd::exporter::LayerType::kDense;
  l.name = name;
  l.in_features = in;
  l.out_features = out;
  const float bound = 1.7f / std::sqrt(static_cast<float>(in));
  for (std::uint32_t i = 0; i < in * out; ++i) {
    l.weights.push_back(w.next(bound));
  }
  for (std::uint32_t i = 0; i < out; ++i) {
    l.bias.push_back(w.next(0.1f));
  }
  return l;
}

inline rbd::exporter::FloatLayer elu(const char* name) {
  rbd::exporter::FloatLayer l;
  l.type = rbd::exporter::LayerType::kActivation;
  l.activation = rbd::exporter::Activation::kElu;
  l.name = name;
  return l;
}

inline rbd::exporter::FloatLayer pool(const char* name) {
  rbd::exporter::FloatLayer l;
  l.type = rbd::exporter::LayerType::kMaxPool2d;
  l.name = name;
  return l;
}

inline rbd::exporter::FloatLayer affine(WeightStream& w, std::uint32_t channels, const char* name) {
  rbd::exporter::FloatLayer l;
  l.type = rbd::exporter::LayerType::kChannelAffine;
  l.name = name;
  l.in_channels = channels;
  for (std::uint32_t c = 0; c < channels; ++c) {
    l.weights.push_back(1.0f + w.next(0.5f));
    l.bias.push_back(w.next(0.2f));
  }
  return l;
}

inline rbd::exporter::FloatLayer upsample(const char* name) {
  rbd::exporter::FloatLayer l;
  l.type = rbd::exporter::LayerType::kUpsample;
  l.name = name;
  return l;
}

// The paper's encoder (BatchNorm already folded away) and a decoder from
// 6 numbers to 3 x 28 x 28 with one unfoldable BatchNorm (a channel affine
// before a padded convolution), as in the trained decoder.
inline rbd::exporter::ModelSpec paper_size_spec(std::uint64_t seed, bool with_decoder = true) {
  using rbd::exporter::FloatNetwork;
  WeightStream w(seed);
  rbd::exporter::ModelSpec s;
  FloatNetwork& e = s.encoder;
  e.input = {3, 28, 28};
  e.layers = {conv(w, 3, 16, 3, 0, "conv1"),   elu("elu1"), conv(w, 16, 16, 3, 0, "conv2"), elu("elu2"),
              pool("pool1"),                   conv(w, 16, 32, 3, 0, "conv3"),             elu("elu3"),
              conv(w, 32, 32, 3, 0, "conv4"),  elu("elu4"), pool("pool2"),
              dense(w, 512, 120, "fc1"),       elu("elu5"), dense(w, 120, 84, "fc2"),      elu("elu6"),
              dense(w, 84, 6, "fc3")};
  if (with_decoder) {
    FloatNetwork d;
    d.input = {6, 1, 1};
    rbd::exporter::FloatLayer fc3 = dense(w, 120, 512, "dfc3");
    fc3.output_view = rbd::exporter::TensorShape{32, 4, 4};
    d.layers = {dense(w, 6, 84, "dfc1"),          elu("delu1"), dense(w, 84, 120, "dfc2"), elu("delu2"), fc3,
                elu("delu3"),                      upsample("up1"), conv(w, 32, 32, 3, 1, "dconv1"), elu("delu4"),
                affine(w, 32, "dbn1"),             upsample("up2"),                   conv(w, 32, 16, 3, 1, "dconv2"), elu("delu5"), upsample("up3"),
                conv(w, 16, 3, 5, 0, "dconv3")};
    s.decoder = d;
  }
  s.J = Eigen::Vector3d(5.0 / 12.0, 17.0 / 12.0, 20.0 / 12.0).asDiagonal();
  s.dt = 1e-3;
  s.substeps = 1;
  s.body = "prism";
  s.dataset = "synthetic";
  s.run = "test-fixture";
  s.notes = "synthetic test model: pseudo-random weights of the real architecture";
  return s;
}

// A smooth synthetic 28 x 28 RGB frame (no dataset needed).
inline std::vector<std::uint8_t> synthetic_frame(std::uint32_t k) {
  std::vector<std::uint8_t> img(28 * 28 * 3);
  for (std::uint32_t y = 0; y < 28; ++y) {
    for (std::uint32_t x = 0; x < 28; ++x) {
      for (std::uint32_t c = 0; c < 3; ++c) {
        const std::uint32_t v = (x * (3 + c) + y * (5 + 2 * c) + k * 37u + (x * y) % (11 + k % 7)) % 256u;
        img[(y * 28 + x) * 3 + c] = static_cast<std::uint8_t>((x > 4 && x < 23 && y > 4 && y < 23) ? v : 0u);
      }
    }
  }
  return img;
}

// A model file in 4-byte aligned storage, as the runtime requires.
struct AlignedModel {
  std::vector<std::uint32_t> words;
  std::size_t size = 0;
  explicit AlignedModel(const std::string& bytes) : words((bytes.size() + 3) / 4), size(bytes.size()) {
    if (!bytes.empty()) std::memcpy(words.data(), bytes.data(), bytes.size());  // no memcpy from/to null
  }
  const std::uint8_t* data() const { return reinterpret_cast<const std::uint8_t*>(words.data()); }
  std::uint8_t* data() { return reinterpret_cast<std::uint8_t*>(words.data()); }
};

}  // namespace rbd_test
