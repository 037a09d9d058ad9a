#include "rbd/predictor.h"

#include "fb.h"
#include "rbd/detmath.h"
#include "rbd/network.h"
#include "rbd/so3.h"

namespace rbd {
namespace {

std::size_t align4(std::size_t n) noexcept { return (n + 3u) & ~static_cast<std::size_t>(3u); }

std::size_t element_bytes(const Model& m) noexcept { return m.number_type == NumberType::kFloat32 ? 4u : 1u; }

std::uint8_t to_pixel(float v) noexcept {
  const std::int32_t p = detmath::round_to_int(255.0f * v);
  return static_cast<std::uint8_t>(p < 0 ? 0 : (p > 255 ? 255 : p));
}

std::int8_t quantize(float x, const schema::Quant* q) noexcept {
  // In int64: round_to_int saturates at the int32 limits, and adding the
  // zero point there must not overflow (a finite |x| / scale >= 2^31).
  const std::int64_t v = static_cast<std::int64_t>(detmath::round_to_int(x / q->scale())) + q->zero_point();
  return static_cast<std::int8_t>(v < -128 ? -128 : (v > 127 ? 127 : v));
}

// Camera image (HWC bytes) -> CHW network input in the arena's first buffer.
void write_input(const Model& m, const std::uint8_t* image, std::uint8_t* arena) noexcept {
  const std::uint32_t H = m.image_height;
  const std::uint32_t W = m.image_width;
  const std::uint32_t C = m.image_channels;
  const schema::Model* root = static_cast<const schema::Model*>(m.root);
  if (m.number_type == NumberType::kFloat32) {
    float* x = static_cast<float*>(static_cast<void*>(arena));  // 4-byte aligned (init)
    const float pixel_scale = root->image()->pixel_scale();
    const float pixel_offset = root->image()->pixel_offset();
    for (std::uint32_t c = 0; c < C; ++c) {
      for (std::uint32_t p = 0; p < H * W; ++p) {
        x[c * H * W + p] = static_cast<float>(image[p * C + c]) * pixel_scale + pixel_offset;
      }
    }
  } else {
    std::int8_t* x = static_cast<std::int8_t*>(static_cast<void*>(arena));
    for (std::uint32_t c = 0; c < C; ++c) {
      for (std::uint32_t p = 0; p < H * W; ++p) {
        x[c * H * W + p] = static_cast<std::int8_t>(static_cast<std::int32_t>(image[p * C + c]) - 128);
      }
    }
  }
}

// The encoder's output (float, or int8 dequantised with the last layer's quantisation) -> z.
void read_latent(const Model& m, const void* out, float z[6]) noexcept {
  if (m.number_type == NumberType::kFloat32 || m.encoder.float_output) {
    const float* y = static_cast<const float*>(out);
    for (int i = 0; i < 6; ++i) {
      z[i] = y[i];
    }
  } else {
    const auto* layers = static_cast<const schema::Model*>(m.root)->encoder()->layers();
    const schema::Quant* q = layers->Get(layers->size() - 1u)->output_quant();
    const std::int8_t* y = static_cast<const std::int8_t*>(out);
    for (int i = 0; i < 6; ++i) {
      z[i] = q->scale() * static_cast<float>(static_cast<std::int32_t>(y[i]) - q->zero_point());
    }
  }
}

// The decoder's output (CHW, float or int8) -> image (HWC bytes).
void write_image(const Model& m, const void* out, std::uint8_t* image) noexcept {
  const std::uint32_t H = m.image_height;
  const std::uint32_t W = m.image_width;
  const std::uint32_t C = m.image_channels;
  if (m.number_type == NumberType::kFloat32) {
    const float* y = static_cast<const float*>(out);
    for (std::uint32_t c = 0; c < C; ++c) {
      for (std::uint32_t p = 0; p < H * W; ++p) {
        image[p * C + c] = to_pixel(y[c * H * W + p]);
      }
    }
  } else {
    const auto* layers = static_cast<const schema::Model*>(m.root)->decoder()->layers();
    const schema::Quant* q = layers->Get(layers->size() - 1u)->output_quant();
    const std::int8_t* y = static_cast<const std::int8_t*>(out);
    for (std::uint32_t c = 0; c < C; ++c) {
      for (std::uint32_t p = 0; p < H * W; ++p) {
        image[p * C + c] =
            to_pixel(q->scale() * static_cast<float>(static_cast<std::int32_t>(y[c * H * W + p]) - q->zero_point()));
      }
    }
  }
}

}  // namespace

Status Predictor::init(const Model& model, void* arena, std::size_t arena_bytes) noexcept {
  model_ = nullptr;
  // The alignment check needs the address as an integer.
  if (model.root == nullptr || arena == nullptr ||
      (reinterpret_cast<std::uintptr_t>(arena) & 3u) != 0u) {  // NOLINT(cppcoreguidelines-pro-type-reinterpret-cast)
    return Status::kInvalidArgument;
  }
  if (arena_bytes < required_arena_bytes(model)) {
    return Status::kArenaTooSmall;
  }
  std::size_t buf0 = model.encoder.buffer_elements[0];
  if (model.has_decoder && model.decoder.buffer_elements[0] > buf0) {
    buf0 = model.decoder.buffer_elements[0];
  }
  model_ = &model;
  arena_ = static_cast<std::uint8_t*>(arena);
  second_buffer_offset_ = align4(buf0 * element_bytes(model));
  used_ = 0;
  return Status::kOk;
}

Status Predictor::run(std::uint32_t network, const void** output) noexcept {
  const NetworkPlan& plan = network == 0u ? model_->encoder : model_->decoder;
  void* const buffers[2] = {arena_, arena_ + second_buffer_offset_};
  const std::size_t e = element_bytes(*model_);
  const std::size_t end0 = plan.buffer_elements[0] * e;
  const std::size_t end1 = second_buffer_offset_ + plan.buffer_elements[1] * e;
  used_ = end0 > used_ ? end0 : used_;
  used_ = end1 > used_ ? end1 : used_;
  return run_network(*model_, network == 0u ? NetworkId::kEncoder : NetworkId::kDecoder, buffers, output);
}

Status Predictor::encode(const std::uint8_t* image, std::size_t image_bytes, Mat3* inertial_R_body,
                         float latent[6]) noexcept {
  if (model_ == nullptr) {
    return Status::kNotInitialised;
  }
  if (image == nullptr || inertial_R_body == nullptr) {
    return Status::kInvalidArgument;
  }
  const std::uint32_t H = model_->image_height;
  const std::uint32_t W = model_->image_width;
  const std::uint32_t C = model_->image_channels;
  if (image_bytes != static_cast<std::size_t>(H) * W * C) {
    return Status::kImageMismatch;
  }
  write_input(*model_, image, arena_);
  const void* out = nullptr;
  const Status st = run(0u, &out);
  if (!ok(st)) {
    return st;
  }
  float z[6];
  read_latent(*model_, out, z);
  if (latent != nullptr) {
    for (int i = 0; i < 6; ++i) {
      latent[i] = z[i];
    }
  }
  return s2s2_to_rotation(z, inertial_R_body);
}

Status Predictor::estimate_state(const std::uint8_t* frame_t, const std::uint8_t* frame_t1, std::size_t image_bytes,
                                 EstimatedState* state) noexcept {
  if (state == nullptr) {
    return Status::kInvalidArgument;
  }
  EstimatedState s{};
  Mat3 R_t1{};
  Status st = encode(frame_t, image_bytes, &s.inertial_R_body);
  if (ok(st)) {
    st = encode(frame_t1, image_bytes, &R_t1);
  }
  if (ok(st)) {
    st = body_angular_velocity(s.inertial_R_body, R_t1, model_->integrator.dt, &s.omega_body);
  }
  if (ok(st)) {
    st = shepperd_quaternion(s.inertial_R_body, &s.inertial_q_body);
  }
  if (!ok(st)) {
    return st;
  }
  s.pi_body = body_momentum_from_angular_velocity(s.omega_body, model_->inertia.J);
  // A tiny dt or a large J can overflow pi = J omega.
  if (!detmath::is_finite(s.pi_body.x) || !detmath::is_finite(s.pi_body.y) || !detmath::is_finite(s.pi_body.z)) {
    return Status::kNotFinite;
  }
  // A flipped encoding of either frame gives a rate no rollout can follow.
  st = check_step_rotation(s.pi_body, model_->inertia.J_inv,
                           model_->integrator.dt / static_cast<float>(model_->integrator.substeps));
  if (!ok(st)) {
    return st;
  }
  *state = s;
  return Status::kOk;
}

Status Predictor::estimate_state_fitted(const Mat3* inertial_R_body, std::uint32_t n_frames, EstimatedState* state,
                                        StateFit* fit) const noexcept {
  if (model_ == nullptr) {
    return Status::kNotInitialised;
  }
  if (state == nullptr) {
    return Status::kInvalidArgument;
  }
  StateFit f{};
  const Status st = fit_state(inertial_R_body, n_frames, model_->inertia, model_->integrator, &f);
  if (!ok(st)) {
    return st;
  }
  EstimatedState s{};
  s.inertial_q_body = f.last.inertial_q_body;
  s.inertial_R_body = quat_to_matrix(s.inertial_q_body);
  s.pi_body = f.last.pi_body;
  s.omega_body = body_angular_velocity_from_momentum(s.pi_body, model_->inertia.J_inv);
  *state = s;
  if (fit != nullptr) {
    *fit = f;
  }
  return Status::kOk;
}

TrackerConfig Predictor::tracker_config() const noexcept {
  return tracker_config_with_sigma(model_ == nullptr ? 0.0f : model_->measurement_sigma);
}

Status Predictor::filter_init(const TrackerConfig& config, AttitudeTracker* tracker) const noexcept {
  if (model_ == nullptr) {
    return Status::kNotInitialised;
  }
  return tracker_init(config, tracker);
}

Status Predictor::filter_update(const std::uint8_t* frame, std::size_t image_bytes, const TrackerConfig& config,
                                AttitudeTracker* tracker, FilterInnovation* innovation) noexcept {
  if (model_ == nullptr) {
    return Status::kNotInitialised;
  }
  if (tracker == nullptr) {
    return Status::kInvalidArgument;
  }
  Mat3 R{};
  const Status st = encode(frame, image_bytes, &R);
  if (!ok(st)) {
    return st;
  }
  return tracker_measure(R, model_->inertia, model_->integrator, config, tracker, innovation);
}

Status Predictor::filter_skip(const TrackerConfig& config, AttitudeTracker* tracker) const noexcept {
  if (model_ == nullptr) {
    return Status::kNotInitialised;
  }
  return tracker_miss(model_->inertia, model_->integrator, config, tracker);
}

Status Predictor::filter_state(const AttitudeTracker& tracker, EstimatedState* state) const noexcept {
  if (model_ == nullptr || !tracker.acquired) {
    return Status::kNotInitialised;
  }
  if (state == nullptr) {
    return Status::kInvalidArgument;
  }
  EstimatedState s{};
  s.inertial_q_body = tracker.filter.estimate.inertial_q_body;
  s.inertial_R_body = quat_to_matrix(s.inertial_q_body);
  s.pi_body = tracker.filter.estimate.pi_body;
  s.omega_body = body_angular_velocity_from_momentum(s.pi_body, model_->inertia.J_inv);
  *state = s;
  return Status::kOk;
}

Status Predictor::filter_predict(const AttitudeTracker& tracker, std::uint32_t n_steps, RigidBodyState* out,
                                 std::uint32_t capacity) const noexcept {
  if (model_ == nullptr || !tracker.acquired) {
    return Status::kNotInitialised;
  }
  return rbd::rollout(tracker.filter.estimate, model_->inertia, model_->integrator, n_steps, out, capacity);
}

Status Predictor::rollout(const RigidBodyState& initial, std::uint32_t n_steps, RigidBodyState* out,
                          std::uint32_t capacity) const noexcept {
  if (model_ == nullptr) {
    return Status::kNotInitialised;
  }
  return rbd::rollout(initial, model_->inertia, model_->integrator, n_steps, out, capacity);
}

Status Predictor::decode(const Mat3& inertial_R_body, std::uint8_t* image, std::size_t image_bytes) noexcept {
  if (model_ == nullptr) {
    return Status::kNotInitialised;
  }
  if (!model_->has_decoder) {
    return Status::kNoDecoder;
  }
  if (image == nullptr) {
    return Status::kInvalidArgument;
  }
  const std::uint32_t H = model_->image_height;
  const std::uint32_t W = model_->image_width;
  const std::uint32_t C = model_->image_channels;
  if (image_bytes != static_cast<std::size_t>(H) * W * C) {
    return Status::kImageMismatch;
  }
  if (!all_finite(inertial_R_body)) {
    return Status::kNotFinite;
  }
  // f^-1(R) = (e1, e2), the first two columns.
  const float z[6] = {inertial_R_body.m[0][0], inertial_R_body.m[1][0], inertial_R_body.m[2][0],
                      inertial_R_body.m[0][1], inertial_R_body.m[1][1], inertial_R_body.m[2][1]};
  const schema::Model* root = static_cast<const schema::Model*>(model_->root);
  if (model_->number_type == NumberType::kFloat32) {
    float* x = static_cast<float*>(static_cast<void*>(arena_));  // 4-byte aligned (init)
    for (int i = 0; i < 6; ++i) {
      x[i] = z[i];
    }
  } else {
    std::int8_t* x = static_cast<std::int8_t*>(static_cast<void*>(arena_));
    for (int i = 0; i < 6; ++i) {
      x[i] = quantize(z[i], root->decoder()->input_quant());
    }
  }
  const void* out = nullptr;
  const Status st = run(1u, &out);
  if (!ok(st)) {
    return st;
  }
  write_image(*model_, out, image);
  return Status::kOk;
}

}  // namespace rbd
