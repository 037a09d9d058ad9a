#include "model_import.h"

#include <torch/torch.h>

#include <map>
#include <set>
#include <stdexcept>
#include <string>

namespace rbd::exporter {
namespace {

using Tensors = std::map<std::string, torch::Tensor>;

// LibTorch's BatchNorm eps, which the trainer uses (torch_networks.cpp).
constexpr double kBatchNormEps = 1e-5;

Tensors tensors_of(trainer::SequenceModel& model) {
  Tensors t;
  for (const auto& kv : model.named_parameters()) t[kv.key()] = kv.value();
  for (const auto& kv : model.named_buffers()) t[kv.key()] = kv.value();
  return t;
}

torch::Tensor& tensor(Tensors& t, const std::string& name, const std::string& why) {
  const auto it = t.find(name);
  if (it == t.end()) throw std::runtime_error("model file: " + why + ", but the trainer's so3 model has no tensor '" + name + "'");
  return it->second;
}

void copy_values(torch::Tensor& dst, const std::vector<float>& values, const std::string& name) {
  if (static_cast<std::int64_t>(values.size()) != dst.numel()) {
    throw std::runtime_error("model file: " + name + " has " + std::to_string(values.size()) + " values, the trainer's " +
                             std::to_string(dst.numel()));
  }
  const torch::Tensor src = torch::from_blob(const_cast<float*>(values.data()), dst.sizes(), torch::kFloat32);
  dst.copy_(src);
}

// An identity BatchNorm in eval mode, or (scale, offset) as its affine.
void set_batchnorm(Tensors& t, const std::string& prefix, const std::vector<float>* scale,
                   const std::vector<float>* offset) {
  torch::Tensor& weight = tensor(t, prefix + ".weight", "a BatchNorm");
  torch::Tensor& bias = tensor(t, prefix + ".bias", "a BatchNorm");
  if (scale != nullptr) {
    copy_values(weight, *scale, prefix + " scale");
    copy_values(bias, *offset, prefix + " offset");
  } else {
    weight.fill_(1.0);
    bias.fill_(0.0);
  }
  tensor(t, prefix + ".running_mean", "a BatchNorm").fill_(0.0);
  // sqrt(var + eps) == 1 in float32.
  tensor(t, prefix + ".running_var", "a BatchNorm").fill_(1.0 - kBatchNormEps);
}

// Copies one network's conv and dense layers (named as the trainer's
// tensors: torch_networks.cpp) and its channel affines (the decoder's bn1);
// returns the linear layers' names.
std::set<std::string> load_network(const FloatNetwork& net, const std::string& prefix, Tensors& t) {
  std::set<std::string> linear;
  for (const FloatLayer& l : net.layers) {
    if (l.type == LayerType::kConv2d || l.type == LayerType::kDense) {
      if (l.name.rfind(prefix + ".", 0) != 0) throw std::runtime_error("model file: layer '" + l.name + "' is not named " + prefix + ".*");
      copy_values(tensor(t, l.name + ".weight", "layer " + l.name), l.weights, l.name + " weights");
      copy_values(tensor(t, l.name + ".bias", "layer " + l.name), l.bias, l.name + " bias");
      linear.insert(l.name);
    } else if (l.type == LayerType::kChannelAffine) {
      set_batchnorm(t, prefix + "." + l.name, &l.weights, &l.bias);
    }
  }
  return linear;
}

}  // namespace

std::int64_t trainer_encoder_width(const ModelSpec& spec) {
  if (spec.encoder.layers.empty() || spec.encoder.layers.front().type != LayerType::kConv2d ||
      spec.encoder.layers.front().name != "encoder.conv1") {
    throw std::runtime_error("model file: the encoder does not start with the trainer's encoder.conv1");
  }
  const std::uint32_t c1 = spec.encoder.layers.front().out_channels;
  if (c1 % 16 != 0 || c1 < 16 || c1 > 64) {
    throw std::runtime_error("model file: encoder.conv1 has " + std::to_string(c1) +
                             " output channels, not 16 x a width of 1..4 (the trainer's encoders)");
  }
  return c1 / 16;
}

void load_spec_into(const ModelSpec& spec, trainer::SequenceModel& model) {
  if (!spec.decoder) throw std::runtime_error("model file: no decoder (the trainer's so3 model needs one)");
  torch::NoGradGuard no_grad;
  Tensors t = tensors_of(model);
  // Every BatchNorm the identity first; the file's affines then overwrite theirs.
  for (const auto& [name, value] : t) {
    const std::string suffix = ".running_var";
    if (name.size() > suffix.size() && name.compare(name.size() - suffix.size(), suffix.size(), suffix) == 0) {
      set_batchnorm(t, name.substr(0, name.size() - suffix.size()), nullptr, nullptr);
    }
  }
  std::set<std::string> linear = load_network(spec.encoder, "encoder", t);
  const std::set<std::string> decoder = load_network(*spec.decoder, "decoder", t);
  linear.insert(decoder.begin(), decoder.end());
  for (const auto& [name, value] : t) {
    const std::string suffix = ".weight";
    if (value.dim() < 2 || name.size() <= suffix.size() || name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0) {
      continue;
    }
    if (!linear.count(name.substr(0, name.size() - suffix.size()))) {
      throw std::runtime_error("model file: the trainer's layer " + name.substr(0, name.size() - suffix.size()) + " is not in the file");
    }
  }
  torch::Tensor J = torch::empty({3, 3}, torch::kFloat64);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) J[r][c] = spec.J(r, c);
  model.set_inertia(J.to(torch::kFloat32));
}

}  // namespace rbd::exporter
