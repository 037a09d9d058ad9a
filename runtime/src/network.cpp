#include "rbd/network.h"

#include <atomic>

#include "fb.h"
#include "kernels/reference.h"

namespace rbd {
namespace {

// The process-wide kernel choice. Constant-initialised (no guard); relaxed:
// a choice is made before the networks run.
std::atomic<std::uint8_t>& kernel_choice_state() noexcept {
  static std::atomic<std::uint8_t> state{static_cast<std::uint8_t>(KernelChoice::kAuto)};
  return state;
}

kernels::Conv2dGeometry geometry(const schema::Conv2d* p, const schema::Shape& in, const schema::Shape& out) noexcept {
  return {in.channels(), in.height(), in.width(), out.channels(), out.height(), out.width(), p->kernel(), p->stride(),
          p->padding()};
}

// Max-pool and up-sampling only move values, the same for every element type.
template <typename T>
void rearrange(const schema::Layer* layer, const schema::Shape& in, const T* src, T* dst) noexcept {
  const schema::Shape& out = *layer->output_shape();
  if (const schema::MaxPool2d* p = layer->params_as_MaxPool2d()) {
    kernels::maxpool2d_fast(in.channels(), in.height(), in.width(), p->size(), p->stride(), out.height(), out.width(),
                            src, dst);
  } else if (const schema::Upsample* u = layer->params_as_Upsample()) {
    kernels::upsample_nearest_fast(in.channels(), in.height(), in.width(), u->factor(), src, dst);
  }
}

// One layer, float32. Returns true when the output went to the other buffer.
bool layer_f32(const schema::Layer* layer, const schema::Shape& in, const float* src, float* dst, float* self) noexcept {
  const schema::Shape& out = *layer->output_shape();
  switch (layer->params_type()) {
    case schema::LayerParams::Conv2d: {
      const schema::Conv2d* p = layer->params_as_Conv2d();
      kernels::conv2d_f32_fast(geometry(p, in, out), src, p->weights_f32()->data(), p->bias_f32()->data(), dst);
      return true;
    }
    case schema::LayerParams::Dense: {
      const schema::Dense* p = layer->params_as_Dense();
      kernels::dense_f32_fast(p->in_features(), p->out_features(), src, p->weights_f32()->data(), p->bias_f32()->data(), dst);
      return true;
    }
    case schema::LayerParams::MaxPool2d:
    case schema::LayerParams::Upsample:
      rearrange(layer, in, src, dst);
      return true;
    case schema::LayerParams::Activation: {
      const schema::Activation* p = layer->params_as_Activation();
      kernels::activation_f32_fast(p->kind(), p->alpha(), out.channels() * out.height() * out.width(), self);
      return false;
    }
    case schema::LayerParams::ChannelAffine: {
      const schema::ChannelAffine* p = layer->params_as_ChannelAffine();
      kernels::channel_affine_f32(out.channels(), out.height() * out.width(), p->scale_f32()->data(),
                                  p->offset_f32()->data(), self);
      return false;
    }
    default:
      return false;  // unreachable: load_model rejected other kinds
  }
}

bool layer_i8(const schema::Layer* layer, const schema::Shape& in, std::int32_t zp_in, const std::int8_t* src,
              std::int8_t* dst, std::int8_t* self) noexcept {
  const schema::Shape& out = *layer->output_shape();
  if (const schema::Dense* d = layer->params_as_Dense(); d != nullptr && d->dequantize_scale() != nullptr) {
    // Float output (the verifier allows it on the encoder's last layer only; dst is 4-byte aligned).
    kernels::dense_i8_to_f32_fast(d->in_features(), d->out_features(), src, zp_in, d->weights_i8()->data(),
                             d->bias_i32()->data(), d->dequantize_scale()->data(),
                             static_cast<float*>(static_cast<void*>(dst)));
    return true;
  }
  const std::int32_t zp_out = layer->output_quant()->zero_point();
  switch (layer->params_type()) {
    case schema::LayerParams::Conv2d: {
      const schema::Conv2d* p = layer->params_as_Conv2d();
      kernels::conv2d_i8_fast(geometry(p, in, out), src, zp_in, p->weights_i8()->data(), p->bias_i32()->data(),
                              p->multiplier()->data(), p->shift()->data(), zp_out, dst);
      return true;
    }
    case schema::LayerParams::Dense: {
      const schema::Dense* p = layer->params_as_Dense();
      kernels::dense_i8_fast(p->in_features(), p->out_features(), src, zp_in, p->weights_i8()->data(), p->bias_i32()->data(),
                        p->multiplier()->data(), p->shift()->data(), zp_out, dst);
      return true;
    }
    case schema::LayerParams::MaxPool2d:
    case schema::LayerParams::Upsample:
      rearrange(layer, in, src, dst);
      return true;
    case schema::LayerParams::Activation: {
      kernels::lookup_i8_fast(out.channels() * out.height() * out.width(), layer->params_as_Activation()->table_i8()->data(),
                         self);
      return false;
    }
    case schema::LayerParams::ChannelAffine: {
      const schema::ChannelAffine* p = layer->params_as_ChannelAffine();
      kernels::channel_affine_i8(out.channels(), out.height() * out.width(), zp_in, p->weights_i8()->data(),
                                 p->bias_i32()->data(), p->multiplier()->data(), p->shift()->data(), zp_out, self);
      return false;
    }
    default:
      return false;
  }
}

}  // namespace

Status run_network(const Model& model, NetworkId network, void* const buffers[2], const void** output,
                   LayerObserver observer, void* context) noexcept {
  if (model.root == nullptr || buffers == nullptr || buffers[0] == nullptr || buffers[1] == nullptr ||
      output == nullptr) {
    return Status::kInvalidArgument;
  }
  const schema::Model* root = static_cast<const schema::Model*>(model.root);
  const schema::Network* net = network == NetworkId::kEncoder ? root->encoder() : root->decoder();
  if (net == nullptr) {
    return Status::kNoDecoder;
  }
  const auto* layers = net->layers();
  std::uint32_t current = 0;
  schema::Shape shape = *net->input_shape();
  if (model.number_type == NumberType::kFloat32) {
    float* const buf[2] = {static_cast<float*>(buffers[0]), static_cast<float*>(buffers[1])};
    for (flatbuffers::uoffset_t i = 0; i < layers->size(); ++i) {
      const schema::Layer* layer = layers->Get(i);
      if (layer_f32(layer, shape, buf[current], buf[current ^ 1u], buf[current])) {
        current ^= 1u;
      }
      shape = *layer->output_shape();
      if (observer != nullptr) {
        observer(context, i, buf[current], shape.channels() * shape.height() * shape.width());
      }
    }
    *output = buf[current];
  } else {
    std::int8_t* const buf[2] = {static_cast<std::int8_t*>(buffers[0]), static_cast<std::int8_t*>(buffers[1])};
    std::int32_t zp = net->input_quant()->zero_point();
    for (flatbuffers::uoffset_t i = 0; i < layers->size(); ++i) {
      const schema::Layer* layer = layers->Get(i);
      if (layer_i8(layer, shape, zp, buf[current], buf[current ^ 1u], buf[current])) {
        current ^= 1u;
      }
      shape = *layer->output_shape();
      zp = layer->output_quant() != nullptr ? layer->output_quant()->zero_point() : 0;
      if (observer != nullptr) {
        observer(context, i, buf[current], shape.channels() * shape.height() * shape.width());
      }
    }
    *output = buf[current];
  }
  return Status::kOk;
}

void set_kernel_choice(KernelChoice choice) noexcept {
  kernel_choice_state().store(static_cast<std::uint8_t>(choice), std::memory_order_relaxed);
}

KernelChoice kernel_choice() noexcept {
  return static_cast<KernelChoice>(kernel_choice_state().load(std::memory_order_relaxed));
}

}  // namespace rbd
