#include "rbd/model.h"

#include <cstdint>
#include <limits>

#include "fb.h"
#include "rbd/detmath.h"
#include "rbd/limits.h"

namespace rbd {
namespace {

struct Checker {
  ModelCheck* check;
  std::int32_t network;
  std::int32_t layer;

  Status fail(Status status, const char* reason) const noexcept {
    if (check != nullptr) {
      *check = {status, network, layer, reason};
    }
    return status;
  }
};

std::uint64_t elements(const schema::Shape& s) noexcept {
  return static_cast<std::uint64_t>(s.channels()) * s.height() * s.width();
}

bool shape_within_limits(const schema::Shape& s) noexcept {
  return s.channels() >= 1u && s.height() >= 1u && s.width() >= 1u && s.channels() <= kMaxChannels &&
         s.height() <= kMaxSpatial && s.width() <= kMaxSpatial && elements(s) <= kMaxTensorElements;
}

bool same_shape(const schema::Shape& a, const schema::Shape& b) noexcept {
  return a.channels() == b.channels() && a.height() == b.height() && a.width() == b.width();
}

bool valid_quant(const schema::Quant* q) noexcept {
  return q != nullptr && detmath::is_finite(q->scale()) && q->scale() > 0.0f && q->zero_point() >= -128 &&
         q->zero_point() <= 127;
}

template <typename V>
bool has_length(const V* v, std::uint64_t n) noexcept {
  return v != nullptr && static_cast<std::uint64_t>(v->size()) == n;
}

template <typename V>
bool all_finite(const V* v) noexcept {
  for (flatbuffers::uoffset_t i = 0; i < v->size(); ++i) {
    if (!detmath::is_finite(v->Get(i))) {
      return false;
    }
  }
  return true;
}

// The int32 accumulator bound of an int8 linear layer with `out` channels
// and `fan_in` (<= kMaxFanIn) terms per output, whose weights and bias have
// the right lengths: |acc| <= fan_in * 127 * 255 + |bias| < 2^31, and no
// weight is -128 (symmetric weights are in [-127, 127]).
Status check_int8_accumulator(const Checker& c, std::uint32_t out, std::uint64_t fan_in,
                              const flatbuffers::Vector<std::int8_t>* w,
                              const flatbuffers::Vector<std::int32_t>* b) noexcept {
  const std::int64_t headroom =
      std::int64_t{std::numeric_limits<std::int32_t>::max()} - static_cast<std::int64_t>(fan_in) * 127 * 255;
  for (std::uint32_t o = 0; o < out; ++o) {
    const std::int64_t bias = b->Get(o);
    if (bias > headroom || -bias > headroom) {
      return c.fail(Status::kModelQuantisation, "int32 bias so large that the accumulator could overflow");
    }
  }
  for (flatbuffers::uoffset_t i = 0; i < w->size(); ++i) {
    if (w->Get(i) == -128) {
      return c.fail(Status::kModelQuantisation, "int8 weight -128 (symmetric weights are in [-127, 127])");
    }
  }
  return Status::kOk;
}

// Int8 requantisation parameters and the accumulator bound of a linear
// layer with `out` channels and `fan_in` terms per output.
Status check_int8_linear(const Checker& c, std::uint32_t out, std::uint64_t fan_in, std::uint64_t weight_count,
                         const flatbuffers::Vector<std::int8_t>* w, const flatbuffers::Vector<std::int32_t>* b,
                         const flatbuffers::Vector<std::int32_t>* multiplier,
                         const flatbuffers::Vector<std::uint8_t>* shift) noexcept {
  if (!has_length(w, weight_count) || !has_length(b, out) || !has_length(multiplier, out) || !has_length(shift, out)) {
    return c.fail(Status::kModelParameters, "int8 weights, bias, multiplier or shift missing or of the wrong length");
  }
  if (fan_in > kMaxFanIn) {
    return c.fail(Status::kModelLimits, "fan-in above kMaxFanIn (int32 accumulator bound)");
  }
  for (std::uint32_t o = 0; o < out; ++o) {
    if (multiplier->Get(o) < (1 << 30) || shift->Get(o) < 1u || shift->Get(o) > 62u) {
      return c.fail(Status::kModelQuantisation, "requantisation multiplier outside [2^30, 2^31) or shift outside [1, 62]");
    }
  }
  return check_int8_accumulator(c, out, fan_in, w, b);
}

template <typename L>
Status check_float_linear(const Checker& c, std::uint32_t out, std::uint64_t weight_count, const L* layer) noexcept {
  if (!has_length(layer->weights_f32(), weight_count) || !has_length(layer->bias_f32(), out)) {
    return c.fail(Status::kModelParameters, "float weights or bias missing or of the wrong length");
  }
  if (!all_finite(layer->weights_f32()) || !all_finite(layer->bias_f32())) {
    return c.fail(Status::kModelParameters, "non-finite float weight or bias");
  }
  return Status::kOk;
}

// One layer as the per-kind checks see it: its input and output tensors.
struct LayerIo {
  const schema::Shape* in;
  const schema::Shape* out;
  const schema::Quant* in_quant;
  const schema::Quant* out_quant;
  bool int8;
  bool float_output;  // int8 dense layer with a float32 output (the encoder's last)
};

bool keeps_quant(const LayerIo& io) noexcept {
  return io.out_quant->scale() == io.in_quant->scale() && io.out_quant->zero_point() == io.in_quant->zero_point();
}

Status check_conv2d(const Checker& c, const schema::Conv2d* p, const LayerIo& io, NetworkPlan* plan) noexcept {
  const schema::Shape& shape = *io.in;
  const schema::Shape& out = *io.out;
  const std::uint32_t k = p->kernel();
  if (p->in_channels() != shape.channels() || p->out_channels() != out.channels()) {
    return c.fail(Status::kModelShapes, "conv2d channel counts do not match the tensors");
  }
  if (k < 1u || k > kMaxKernel || p->stride() < 1u || p->padding() >= k) {
    return c.fail(Status::kModelLimits, "conv2d kernel, stride or padding out of range");
  }
  const std::uint64_t padded_h = static_cast<std::uint64_t>(shape.height()) + 2u * static_cast<std::uint64_t>(p->padding());
  const std::uint64_t padded_w = static_cast<std::uint64_t>(shape.width()) + 2u * static_cast<std::uint64_t>(p->padding());
  if (padded_h < k || padded_w < k || (padded_h - k) / p->stride() + 1u != out.height() ||
      (padded_w - k) / p->stride() + 1u != out.width()) {
    return c.fail(Status::kModelShapes, "conv2d output size does not follow from input, kernel, stride, padding");
  }
  const std::uint64_t fan_in = static_cast<std::uint64_t>(p->in_channels()) * k * k;
  const std::uint64_t weights = fan_in * p->out_channels();
  const Status st = io.int8 ? check_int8_linear(c, p->out_channels(), fan_in, weights, p->weights_i8(), p->bias_i32(),
                                                p->multiplier(), p->shift())
                            : check_float_linear(c, p->out_channels(), weights, p);
  if (!ok(st)) {
    return st;
  }
  plan->macs += fan_in * elements(out);
  plan->parameters += static_cast<std::uint32_t>(weights + p->out_channels());
  return Status::kOk;
}

Status check_dense(const Checker& c, const schema::Dense* p, const LayerIo& io, NetworkPlan* plan) noexcept {
  if (p->in_features() != elements(*io.in) || p->out_features() != elements(*io.out)) {
    return c.fail(Status::kModelShapes, "dense feature counts do not match the tensors");
  }
  const std::uint64_t weights = static_cast<std::uint64_t>(p->in_features()) * p->out_features();
  if (io.float_output) {
    // Multiplier and shift are unused; weights, bias and the accumulator bound still apply.
    if (!has_length(p->weights_i8(), weights) || !has_length(p->bias_i32(), p->out_features())) {
      return c.fail(Status::kModelParameters, "int8 weights or bias missing or of the wrong length");
    }
    if (p->in_features() > kMaxFanIn) {
      return c.fail(Status::kModelLimits, "fan-in above kMaxFanIn (int32 accumulator bound)");
    }
  }
  const Status st =
      io.float_output ? check_int8_accumulator(c, p->out_features(), p->in_features(), p->weights_i8(), p->bias_i32())
      : io.int8       ? check_int8_linear(c, p->out_features(), p->in_features(), weights, p->weights_i8(),
                                          p->bias_i32(), p->multiplier(), p->shift())
                      : check_float_linear(c, p->out_features(), weights, p);
  if (!ok(st)) {
    return st;
  }
  plan->macs += weights;
  plan->parameters += static_cast<std::uint32_t>(weights + p->out_features());
  return Status::kOk;
}

Status check_max_pool(const Checker& c, const schema::MaxPool2d* p, const LayerIo& io) noexcept {
  const schema::Shape& shape = *io.in;
  const schema::Shape& out = *io.out;
  if (p->size() < 1u || p->size() > kMaxKernel || p->stride() < 1u || p->size() > shape.height() ||
      p->size() > shape.width()) {
    return c.fail(Status::kModelLimits, "max-pool size or stride out of range");
  }
  if (out.channels() != shape.channels() || (shape.height() - p->size()) / p->stride() + 1u != out.height() ||
      (shape.width() - p->size()) / p->stride() + 1u != out.width()) {
    return c.fail(Status::kModelShapes, "max-pool output size does not follow from its input");
  }
  if (io.int8 && !keeps_quant(io)) {
    return c.fail(Status::kModelQuantisation, "int8 max-pool must keep its input quantisation");
  }
  return Status::kOk;
}

Status check_upsample(const Checker& c, const schema::Upsample* p, const LayerIo& io) noexcept {
  const schema::Shape& shape = *io.in;
  const schema::Shape& out = *io.out;
  if (p->factor() < 1u || p->factor() > kMaxUpsample) {
    return c.fail(Status::kModelLimits, "up-sampling factor out of range");
  }
  if (out.channels() != shape.channels() || out.height() != shape.height() * p->factor() ||
      out.width() != shape.width() * p->factor()) {
    return c.fail(Status::kModelShapes, "up-sampling output size does not follow from its input");
  }
  if (io.int8 && !keeps_quant(io)) {
    return c.fail(Status::kModelQuantisation, "int8 up-sampling must keep its input quantisation");
  }
  return Status::kOk;
}

Status check_activation(const Checker& c, const schema::Activation* p, const LayerIo& io) noexcept {
  if (!same_shape(*io.out, *io.in)) {
    return c.fail(Status::kModelShapes, "activation changes the tensor shape");
  }
  if (p->kind() < schema::ActivationKind::MIN || p->kind() > schema::ActivationKind::MAX ||
      !detmath::is_finite(p->alpha())) {
    return c.fail(Status::kModelParameters, "unknown activation kind or non-finite alpha");
  }
  if (io.int8 && !has_length(p->table_i8(), 256u)) {
    return c.fail(Status::kModelParameters, "int8 activation without its 256-entry table");
  }
  return Status::kOk;
}

Status check_channel_affine(const Checker& c, const schema::ChannelAffine* p, const LayerIo& io,
                            NetworkPlan* plan) noexcept {
  if (!same_shape(*io.out, *io.in) || p->channels() != io.in->channels()) {
    return c.fail(Status::kModelShapes, "channel affine changes the tensor shape or has the wrong channel count");
  }
  if (io.int8) {
    const Status st = check_int8_linear(c, p->channels(), 1u, p->channels(), p->weights_i8(), p->bias_i32(),
                                        p->multiplier(), p->shift());
    if (!ok(st)) {
      return st;
    }
  } else if (!has_length(p->scale_f32(), p->channels()) || !has_length(p->offset_f32(), p->channels()) ||
             !all_finite(p->scale_f32()) || !all_finite(p->offset_f32())) {
    return c.fail(Status::kModelParameters, "channel affine scale or offset missing, wrongly sized or not finite");
  }
  plan->macs += elements(*io.out);
  plan->parameters += 2u * p->channels();
  return Status::kOk;
}

// Checks one layer's parameters against its tensors and adds its cost to
// the plan; `in_place` tells whether it writes over its input.
Status check_layer(const Checker& c, const schema::Layer* layer, const LayerIo& io, NetworkPlan* plan,
                   bool* in_place) noexcept {
  *in_place = false;
  switch (layer->params_type()) {
    case schema::LayerParams::Conv2d:
      return check_conv2d(c, layer->params_as_Conv2d(), io, plan);
    case schema::LayerParams::Dense:
      return check_dense(c, layer->params_as_Dense(), io, plan);
    case schema::LayerParams::MaxPool2d:
      return check_max_pool(c, layer->params_as_MaxPool2d(), io);
    case schema::LayerParams::Upsample:
      return check_upsample(c, layer->params_as_Upsample(), io);
    case schema::LayerParams::Activation:
      *in_place = true;
      return check_activation(c, layer->params_as_Activation(), io);
    case schema::LayerParams::ChannelAffine:
      *in_place = true;
      return check_channel_affine(c, layer->params_as_ChannelAffine(), io, plan);
    default:
      return c.fail(Status::kModelParameters, "unknown layer type");
  }
}

// Checks the output tensor of a layer: its shape, and for int8 networks
// either its quantisation or (encoder's last layer only) its float output.
Status check_layer_output(const Checker& c, const schema::Layer* layer, bool last_of_encoder, LayerIo* io) noexcept {
  if (!shape_within_limits(*io->out)) {
    return c.fail(Status::kModelLimits, "layer output shape empty or above the limits");
  }
  const schema::Dense* float_out = layer->params_as_Dense();
  io->float_output = io->int8 && float_out != nullptr && float_out->dequantize_scale() != nullptr;
  if (io->float_output) {
    if (!last_of_encoder) {
      return c.fail(Status::kModelQuantisation, "a float-output dense layer is allowed only as the encoder's last layer");
    }
    if (!has_length(float_out->dequantize_scale(), float_out->out_features()) ||
        !all_finite(float_out->dequantize_scale())) {
      return c.fail(Status::kModelParameters, "dequantize_scale missing, wrongly sized or not finite");
    }
  } else if (io->int8 && !valid_quant(io->out_quant)) {
    return c.fail(Status::kModelQuantisation, "int8 layer without a valid output quantisation");
  }
  return Status::kOk;
}

// Checks one network and computes its plan. The tensor after layer i lives
// in buffer `current`: linear, pooling and up-sampling layers write into the
// other buffer, activations work in place.
Status check_network(const schema::Network* net, NumberType type, std::int32_t index, ModelCheck* check,
                     NetworkPlan* plan) noexcept {
  Checker c{check, index, -1};
  const schema::Shape* in_shape = net->input_shape();
  if (!shape_within_limits(*in_shape)) {
    return c.fail(Status::kModelLimits, "network input shape empty or above the limits");
  }
  const bool int8 = type == NumberType::kInt8;
  if (int8 && !valid_quant(net->input_quant())) {
    return c.fail(Status::kModelQuantisation, "int8 network without a valid input quantisation");
  }
  const auto* layers = net->layers();
  if (layers->size() == 0u || layers->size() > kMaxLayers) {
    return c.fail(Status::kModelLimits, "network has no layers or more than kMaxLayers");
  }
  *plan = {};
  plan->layer_count = layers->size();
  plan->input_elements = static_cast<std::uint32_t>(elements(*in_shape));
  std::uint32_t current = 0;
  std::uint32_t buffer_elements[2] = {plan->input_elements, 0u};
  schema::Shape shape = *in_shape;
  const schema::Quant* quant = net->input_quant();
  for (flatbuffers::uoffset_t i = 0; i < layers->size(); ++i) {
    c.layer = static_cast<std::int32_t>(i);
    const schema::Layer* layer = layers->Get(i);
    LayerIo io{&shape, layer->output_shape(), quant, layer->output_quant(), int8, false};
    Status st = check_layer_output(c, layer, index == 0 && i + 1u == layers->size(), &io);
    bool in_place = false;
    if (ok(st)) {
      st = check_layer(c, layer, io, plan, &in_place);
    }
    if (!ok(st)) {
      return st;
    }
    if (!in_place) {
      current ^= 1u;
    }
    // A float output takes 4 bytes per element in an int8 buffer.
    const std::uint32_t n = static_cast<std::uint32_t>(elements(*io.out)) * (io.float_output ? 4u : 1u);
    buffer_elements[current] = n > buffer_elements[current] ? n : buffer_elements[current];
    shape = *io.out;
    quant = io.out_quant;
  }
  plan->output_elements = static_cast<std::uint32_t>(elements(shape));
  const schema::Dense* last = layers->Get(layers->size() - 1u)->params_as_Dense();
  plan->float_output = int8 && last != nullptr && last->dequantize_scale() != nullptr;
  plan->buffer_elements[0] = buffer_elements[0];
  plan->buffer_elements[1] = buffer_elements[1];
  plan->output_buffer = current;
  return Status::kOk;
}

bool read_matrix(const flatbuffers::Vector<float>* v, Mat3* m) noexcept {
  if (!has_length(v, 9u) || !all_finite(v)) {
    return false;
  }
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) {
      m->m[r][k] = v->Get(static_cast<flatbuffers::uoffset_t>(3 * r + k));
    }
  }
  return true;
}

float abs_value(float x) noexcept { return x < 0.0f ? -x : x; }

std::size_t align4(std::size_t n) noexcept { return (n + 3u) & ~static_cast<std::size_t>(3u); }

// The bytes before the schema is read: size, alignment, identifier, verifier.
Status check_buffer(const Checker& c, const std::uint8_t* bytes, std::size_t size) noexcept {
  // The alignment check needs the address as an integer.
  if (bytes == nullptr || size < 8u ||
      (reinterpret_cast<std::uintptr_t>(bytes) & 3u) != 0u ||  // NOLINT(cppcoreguidelines-pro-type-reinterpret-cast)
      size > static_cast<std::size_t>(FLATBUFFERS_MAX_BUFFER_SIZE)) {
    return c.fail(Status::kModelBufferInvalid, "buffer null, shorter than 8 bytes, too large, or not 4-byte aligned");
  }
  if (!schema::ModelBufferHasIdentifier(bytes)) {
    return c.fail(Status::kModelIdentifier, "file identifier is not RBDM");
  }
  flatbuffers::Verifier verifier(bytes, size, kMaxFlatbufferDepth, kMaxFlatbufferTables);
  if (!schema::VerifyModelBuffer(verifier)) {
    return c.fail(Status::kModelMalformed, "FlatBuffers verifier rejected the buffer");
  }
  return Status::kOk;
}

Status check_image(const Checker& c, const schema::ImageSpec* image, Model* m) noexcept {
  if (image->height() < 1u || image->width() < 1u || image->channels() < 1u || image->height() > kMaxImageSide ||
      image->width() > kMaxImageSide || image->channels() > kMaxImageChannels) {
    return c.fail(Status::kModelLimits, "image geometry empty or above the limits");
  }
  if (!detmath::is_finite(image->pixel_scale()) || !detmath::is_finite(image->pixel_offset())) {
    return c.fail(Status::kModelParameters, "non-finite image normalisation");
  }
  m->image_height = image->height();
  m->image_width = image->width();
  m->image_channels = image->channels();
  return Status::kOk;
}

bool matches_image(const schema::Shape& s, const schema::ImageSpec* image) noexcept {
  return s.channels() == image->channels() && s.height() == image->height() && s.width() == image->width();
}

// The encoder (already checked as a network) against the image geometry.
Status check_encoder_io(const Checker& c, const schema::Model* root, const Model& m) noexcept {
  const schema::ImageSpec* image = root->image();
  if (!matches_image(*root->encoder()->input_shape(), image)) {
    return c.fail(Status::kModelShapes, "encoder input shape differs from the image geometry");
  }
  if (m.encoder.output_elements != 6u) {
    return c.fail(Status::kModelShapes, "encoder output is not 6 numbers (S^2 x S^2)");
  }
  if (m.number_type == NumberType::kInt8) {
    // Camera bytes map exactly to int8: q = pixel - 128 with scale 1/255.
    const schema::Quant* q = root->encoder()->input_quant();
    if (image->pixel_scale() != 1.0f / 255.0f || image->pixel_offset() != 0.0f || q->scale() != 1.0f / 255.0f ||
        q->zero_point() != -128) {
      return c.fail(Status::kModelQuantisation, "int8 encoder input must be pixel/255 with scale 1/255, zero point -128");
    }
  }
  return Status::kOk;
}

// The decoder (already checked as a network) against the image geometry.
Status check_decoder_io(const Checker& c, const schema::Model* root, const Model& m) noexcept {
  if (m.decoder.input_elements != 6u) {
    return c.fail(Status::kModelShapes, "decoder input is not 6 numbers");
  }
  const schema::Layer* last = root->decoder()->layers()->Get(root->decoder()->layers()->size() - 1u);
  if (!matches_image(*last->output_shape(), root->image())) {
    return c.fail(Status::kModelShapes, "decoder output shape differs from the image geometry");
  }
  return Status::kOk;
}

// J, the file's J^-1, dt and sub-steps.
Status check_dynamics(const Checker& c, const schema::Dynamics* dyn, Model* m) noexcept {
  Mat3 J{};
  Mat3 J_inv_file{};
  if (!read_matrix(dyn->inertia(), &J) || !read_matrix(dyn->inertia_inv(), &J_inv_file)) {
    return c.fail(Status::kModelInertia, "J or J^-1 is not 9 finite numbers");
  }
  Inertia inertia{};
  if (!ok(make_inertia(J, &inertia))) {
    return c.fail(Status::kModelInertia, "J is not symmetric positive definite");
  }
  // The file's J^-1 (computed by the exporter in double) must agree with
  // the inverse of J to 1e-4 relative.
  float max_abs = 0.0f;
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) {
      max_abs = abs_value(inertia.J_inv.m[r][k]) > max_abs ? abs_value(inertia.J_inv.m[r][k]) : max_abs;
    }
  }
  for (int r = 0; r < 3; ++r) {
    for (int k = 0; k < 3; ++k) {
      if (abs_value(J_inv_file.m[r][k] - inertia.J_inv.m[r][k]) > 1e-4f * max_abs ||
          J_inv_file.m[r][k] != J_inv_file.m[k][r]) {
        return c.fail(Status::kModelInertia, "J^-1 is not the (symmetric) inverse of J");
      }
    }
  }
  m->inertia = {inertia.J, J_inv_file};
  if (!detmath::is_finite(dyn->dt()) || !(dyn->dt() > 0.0f) || dyn->substeps() < 1u || dyn->substeps() > kMaxSubsteps) {
    return c.fail(Status::kModelIntegrator, "dt not finite and positive, or sub-steps outside [1, kMaxSubsteps]");
  }
  m->integrator = {dyn->dt(), dyn->substeps()};
  return Status::kOk;
}

// Version 2's optional attitude noise: finite, in (0, kMaxMeasurementSigma],
// from at least one residual; a version 1 file has none.
Status check_attitude_noise(const Checker& c, const schema::Model* root, Model* m) noexcept {
  const schema::AttitudeNoise* noise = root->attitude_noise();
  m->measurement_sigma = 0.0f;
  if (noise == nullptr) {
    return Status::kOk;
  }
  if (root->format_version() < 2u) {
    return c.fail(Status::kModelParameters, "attitude_noise in a version 1 file");
  }
  const float sigma = noise->measurement_sigma();
  if (!detmath::is_finite(sigma) || !(sigma > 0.0f) || sigma > kMaxMeasurementSigma || noise->residuals() == 0u) {
    return c.fail(Status::kModelParameters, "attitude_noise: measurement_sigma not in (0, 1] rad, or no residuals");
  }
  m->measurement_sigma = sigma;
  return Status::kOk;
}

// Both ping-pong buffers, each as large as the largest tensor that lands in it.
std::size_t arena_bytes(const Model& m) noexcept {
  const std::size_t element = m.number_type == NumberType::kFloat32 ? 4u : 1u;
  std::size_t buf0 = m.encoder.buffer_elements[0];
  std::size_t buf1 = m.encoder.buffer_elements[1];
  if (m.has_decoder) {
    buf0 = m.decoder.buffer_elements[0] > buf0 ? m.decoder.buffer_elements[0] : buf0;
    buf1 = m.decoder.buffer_elements[1] > buf1 ? m.decoder.buffer_elements[1] : buf1;
  }
  return align4(buf0 * element) + align4(buf1 * element);
}

}  // namespace

Status load_model(const std::uint8_t* bytes, std::size_t size, Model* model, ModelCheck* check) noexcept {
  Checker c{check, -1, -1};
  if (model == nullptr) {
    return c.fail(Status::kInvalidArgument, "null model");
  }
  Status st = check_buffer(c, bytes, size);
  if (!ok(st)) {
    return st;
  }
  const schema::Model* root = schema::GetModel(bytes);
  if (root->format_version() < kOldestModelFormatVersion || root->format_version() > kModelFormatVersion) {
    return c.fail(Status::kModelVersion, "unsupported format_version");
  }
  Model m{};
  m.root = root;
  m.file_bytes = size;
  if (root->number_type() == schema::NumberType::Float32) {
    m.number_type = NumberType::kFloat32;
  } else if (root->number_type() == schema::NumberType::Int8) {
    m.number_type = NumberType::kInt8;
  } else {
    return c.fail(Status::kModelParameters, "unknown number type");
  }
  st = check_image(c, root->image(), &m);
  if (!ok(st)) {
    return st;
  }

  st = check_network(root->encoder(), m.number_type, 0, check, &m.encoder);
  if (!ok(st)) {
    return st;
  }
  c.network = 0;
  st = check_encoder_io(c, root, m);
  if (!ok(st)) {
    return st;
  }
  m.has_decoder = root->decoder() != nullptr;
  if (m.has_decoder) {
    st = check_network(root->decoder(), m.number_type, 1, check, &m.decoder);
    if (!ok(st)) {
      return st;
    }
    c.network = 1;
    st = check_decoder_io(c, root, m);
    if (!ok(st)) {
      return st;
    }
  }
  c.network = -1;
  c.layer = -1;

  st = check_dynamics(c, root->dynamics(), &m);
  if (!ok(st)) {
    return st;
  }
  st = check_attitude_noise(c, root, &m);
  if (!ok(st)) {
    return st;
  }
  m.arena_bytes = arena_bytes(m);
  *model = m;
  if (check != nullptr) {
    *check = {Status::kOk, -1, -1, "ok"};
  }
  return Status::kOk;
}

std::size_t required_arena_bytes(const Model& model) noexcept { return model.arena_bytes; }

}  // namespace rbd
