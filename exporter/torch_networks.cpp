#include "torch_networks.h"

#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace rbd::exporter {
namespace {

using Params = std::map<std::string, torch::Tensor>;

std::vector<float> values(const Params& p, const std::string& name) {
  const auto it = p.find(name);
  if (it == p.end()) {
    throw std::runtime_error("checkpoint has no tensor '" + name + "' (not an so3 run of this trainer version?)");
  }
  const torch::Tensor t = it->second.detach().to(torch::kCPU, torch::kFloat32).contiguous();
  return std::vector<float>(t.data_ptr<float>(), t.data_ptr<float>() + t.numel());
}

BatchNorm batchnorm(const Params& p, const std::string& prefix) {
  BatchNorm bn;
  for (auto [field, dst] : {std::pair{"weight", &bn.gamma}, std::pair{"bias", &bn.beta},
                            std::pair{"running_mean", &bn.mean}, std::pair{"running_var", &bn.var}}) {
    const std::vector<float> v = values(p, prefix + "." + field);
    dst->assign(v.begin(), v.end());
  }
  bn.eps = 1e-5;  // LibTorch's default, which the trainer uses
  return bn;
}

void check_size(const FloatLayer& l, const std::string& prefix, std::size_t weights, std::size_t bias) {
  if (l.weights.size() != weights || l.bias.size() != bias) {
    throw std::runtime_error(prefix + ": " + std::to_string(l.weights.size()) + " weights and " +
                             std::to_string(l.bias.size()) + " biases, expected " + std::to_string(weights) + " and " +
                             std::to_string(bias));
  }
}

FloatLayer conv(const Params& p, const std::string& prefix, std::uint32_t in, std::uint32_t out, std::uint32_t pad) {
  FloatLayer l;
  l.type = LayerType::kConv2d;
  l.name = prefix;
  l.in_channels = in;
  l.out_channels = out;
  l.kernel = 3;
  l.padding = pad;
  l.weights = values(p, prefix + ".weight");
  l.bias = values(p, prefix + ".bias");
  check_size(l, prefix, static_cast<std::size_t>(out) * in * 9, out);
  return l;
}

FloatLayer dense(const Params& p, const std::string& prefix, std::uint32_t in, std::uint32_t out) {
  FloatLayer l;
  l.type = LayerType::kDense;
  l.name = prefix;
  l.in_features = in;
  l.out_features = out;
  l.weights = values(p, prefix + ".weight");
  l.bias = values(p, prefix + ".bias");
  check_size(l, prefix, static_cast<std::size_t>(out) * in, out);
  return l;
}

FloatLayer op(LayerType type, const std::string& name) {
  FloatLayer l;
  l.type = type;
  l.name = name;
  if (type == LayerType::kActivation) {
    l.activation = Activation::kElu;
  }
  return l;
}

// The trainer's networks (host_trainer/trainer/models.cpp) as runtime
// layers, with each BatchNorm folded into the next linear layer where that
// is exact and kept as a channel affine where it is not.
// The number of rows (output channels or features) of a layer's weight.
std::uint32_t rows(const Params& p, const std::string& prefix) {
  const auto it = p.find(prefix + ".weight");
  if (it == p.end()) {
    throw std::runtime_error("checkpoint has no tensor '" + prefix + ".weight' (not an so3 run of this trainer version?)");
  }
  return static_cast<std::uint32_t>(it->second.size(0));
}

FloatNetwork encoder_network(const Params& p) {
  // The widths are the checkpoint's (rbd-train --encoder-width); the spatial
  // shapes are fixed: 28 -> 26 -> 24 -> pool 12 -> 10 -> 8 -> pool 4.
  const std::uint32_t c1 = rows(p, "encoder.conv1"), c2 = rows(p, "encoder.conv3");
  const std::uint32_t hidden = rows(p, "encoder.dense1");
  FloatLayer conv3 = conv(p, "encoder.conv3", c1, c2, 0);
  fold_batchnorm_into_next(batchnorm(p, "encoder.bn1"), 144, &conv3);  // after pool, unpadded conv
  FloatLayer dense1 = dense(p, "encoder.dense1", c2 * 16, hidden);
  fold_batchnorm_into_next(batchnorm(p, "encoder.bn2"), 16, &dense1);  // c2 x 4 x 4 flattened
  FloatLayer dense2 = dense(p, "encoder.dense2", hidden, 84);
  fold_batchnorm_into_next(batchnorm(p, "encoder.bn3"), 1, &dense2);
  FloatNetwork n;
  n.input = {3, 28, 28};
  n.layers = {conv(p, "encoder.conv1", 3, c1, 0), op(LayerType::kActivation, "elu1"),
              conv(p, "encoder.conv2", c1, c1, 0), op(LayerType::kActivation, "elu2"),
              op(LayerType::kMaxPool2d, "pool1"),   conv3,
              op(LayerType::kActivation, "elu3"),   conv(p, "encoder.conv4", c2, c2, 0),
              op(LayerType::kActivation, "elu4"),   op(LayerType::kMaxPool2d, "pool2"),
              dense1,                               op(LayerType::kActivation, "elu5"),
              dense2,                               op(LayerType::kActivation, "elu6"),
              dense(p, "encoder.dense3", 84, 6)};
  return n;
}

FloatNetwork decoder_network(const Params& p) {
  FloatLayer dense3 = dense(p, "decoder.dense3", 120, 512);
  dense3.output_view = TensorShape{32, 4, 4};
  FloatLayer conv3 = conv(p, "decoder.conv3", 16, 16, 0);
  // bn2 -> up-sampling -> unpadded conv3: exact to fold (up-sampling copies values).
  fold_batchnorm_into_next(batchnorm(p, "decoder.bn2"), 0, &conv3);
  FloatNetwork n;
  n.input = {6, 1, 1};
  n.layers = {dense(p, "decoder.dense1", 6, 84),
              op(LayerType::kActivation, "elu1"),
              dense(p, "decoder.dense2", 84, 120),
              op(LayerType::kActivation, "elu2"),
              dense3,
              op(LayerType::kActivation, "elu3"),
              op(LayerType::kUpsample, "up1"),
              conv(p, "decoder.conv1", 32, 32, 1),
              op(LayerType::kActivation, "elu4"),
              // bn1 -> up-sampling -> conv2 with zero padding: not foldable.
              batchnorm_as_affine(batchnorm(p, "decoder.bn1"), "bn1"),
              op(LayerType::kUpsample, "up2"),
              conv(p, "decoder.conv2", 32, 16, 1),
              op(LayerType::kActivation, "elu5"),
              op(LayerType::kUpsample, "up3"),
              conv3,
              op(LayerType::kActivation, "elu6"),
              conv(p, "decoder.conv4", 16, 3, 0)};
  return n;
}

Params parameters_of(trainer::SequenceModel& model) {
  Params params;
  for (const auto& kv : model.named_parameters()) params[kv.key()] = kv.value();
  for (const auto& kv : model.named_buffers()) params[kv.key()] = kv.value();
  return params;
}

}  // namespace

FloatNetwork torch_encoder_network(trainer::SequenceModel& model) { return encoder_network(parameters_of(model)); }
FloatNetwork torch_decoder_network(trainer::SequenceModel& model) { return decoder_network(parameters_of(model)); }

}  // namespace rbd::exporter
