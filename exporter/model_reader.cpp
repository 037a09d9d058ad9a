#include "model_reader.h"

#include <stdexcept>

#include "range_search.h"
#include "rbd_model_generated.h"

namespace rbd::exporter {
namespace {

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument("float32 model: " + what); }

std::vector<float> floats(const flatbuffers::Vector<float>* v, const std::string& what) {
  if (v == nullptr) fail(what + " missing");
  return {v->begin(), v->end()};
}

std::string text(const flatbuffers::String* s) { return s == nullptr ? std::string() : s->str(); }

FloatLayer read_layer(const schema::Layer& layer) {
  FloatLayer l;
  l.name = text(layer.name());
  const std::string label = "layer " + l.name;
  if (const schema::Conv2d* c = layer.params_as_Conv2d()) {
    l.type = LayerType::kConv2d;
    l.in_channels = c->in_channels();
    l.out_channels = c->out_channels();
    l.kernel = c->kernel();
    l.stride = c->stride();
    l.padding = c->padding();
    l.weights = floats(c->weights_f32(), label + " weights");
    l.bias = floats(c->bias_f32(), label + " bias");
  } else if (const schema::Dense* d = layer.params_as_Dense()) {
    l.type = LayerType::kDense;
    l.in_features = d->in_features();
    l.out_features = d->out_features();
    l.weights = floats(d->weights_f32(), label + " weights");
    l.bias = floats(d->bias_f32(), label + " bias");
    const schema::Shape* s = layer.output_shape();
    if (s->height() != 1 || s->width() != 1) l.output_view = TensorShape{s->channels(), s->height(), s->width()};
  } else if (const schema::MaxPool2d* p = layer.params_as_MaxPool2d()) {
    l.type = LayerType::kMaxPool2d;
    l.pool_size = p->size();
    l.pool_stride = p->stride();
  } else if (const schema::Upsample* u = layer.params_as_Upsample()) {
    l.type = LayerType::kUpsample;
    l.factor = u->factor();
  } else if (const schema::Activation* a = layer.params_as_Activation()) {
    l.type = LayerType::kActivation;
    l.activation = static_cast<Activation>(static_cast<int>(a->kind()));
    l.alpha = a->alpha();
  } else if (const schema::ChannelAffine* c = layer.params_as_ChannelAffine()) {
    l.type = LayerType::kChannelAffine;
    l.in_channels = c->channels();
    l.weights = floats(c->scale_f32(), label + " scale");
    l.bias = floats(c->offset_f32(), label + " offset");
  } else {
    fail(label + ": unknown layer type");
  }
  return l;
}

FloatNetwork read_network(const schema::Network& net) {
  FloatNetwork n;
  const schema::Shape* in = net.input_shape();
  n.input = {in->channels(), in->height(), in->width()};
  for (const schema::Layer* layer : *net.layers()) n.layers.push_back(read_layer(*layer));
  return n;
}

}  // namespace

ModelSpec spec_from_f32_model(const std::string& f32_model_bytes) {
  const RuntimeModel loaded(f32_model_bytes);  // verifies the file
  if (loaded.model.number_type != rbd::NumberType::kFloat32) fail("the file is not float32");
  const auto* root = static_cast<const schema::Model*>(loaded.model.root);
  ModelSpec spec;
  spec.encoder = read_network(*root->encoder());
  if (root->decoder() != nullptr) spec.decoder = read_network(*root->decoder());
  const schema::Dynamics* dyn = root->dynamics();
  std::array<float, 9> J_inv{};
  for (int i = 0; i < 9; ++i) {
    spec.J(i / 3, i % 3) = static_cast<double>(dyn->inertia()->Get(static_cast<flatbuffers::uoffset_t>(i)));
    J_inv[static_cast<std::size_t>(i)] = dyn->inertia_inv()->Get(static_cast<flatbuffers::uoffset_t>(i));
  }
  spec.stored_J_inv = J_inv;
  spec.dt = static_cast<double>(dyn->dt());
  spec.substeps = dyn->substeps();
  spec.image_height = root->image()->height();
  spec.image_width = root->image()->width();
  spec.image_channels = root->image()->channels();
  if (const schema::AttitudeNoise* n = root->attitude_noise()) {
    spec.attitude_noise = AttitudeNoiseSpec{n->measurement_sigma(), n->residuals(), n->window(), n->observed()};
  }
  spec.float_latent = true;  // ModelSpec's default, which every exported file has; a float32 file does not record it
  if (const schema::Provenance* p = root->provenance()) {
    spec.body = text(p->body());
    spec.dataset = text(p->dataset());
    spec.dataset_hash = text(p->dataset_hash());
    spec.run = text(p->run());
    spec.checkpoint = text(p->checkpoint());
  }
  return spec;
}

}  // namespace rbd::exporter
