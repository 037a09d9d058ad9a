// Model files and the runtime predictor: float kernels against a double
// reference, int8 kernels against an independent integer reference, arena
// accounting, sizes, and rejection of malformed files.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cmath>
#include <cstring>
#include <iostream>
#include <random>
#include <regex>
#include <vector>

#include "model_builder.h"
#include "model_reader.h"
#include "model_fixtures.h"
#include "rbd/limits.h"
#include "rbd/model.h"
#include "rbd/network.h"
#include "rbd/predictor.h"
#include "rbd/rbd.h"
#include "rbd/so3.h"
#include "rbd_model_generated.h"
#include "test_support.h"

namespace {
using namespace rbd::exporter;
using rbd_test::AlignedModel;

// ---- double-precision reference of a float network ----
std::vector<double> reference_forward(const FloatNetwork& net, std::vector<double> x) {
  TensorShape s = net.input;
  const std::vector<TensorShape> shapes = infer_shapes(net);
  for (std::size_t i = 0; i < net.layers.size(); ++i) {
    const FloatLayer& l = net.layers[i];
    const TensorShape o = shapes[i];
    std::vector<double> y(o.elements(), 0.0);
    switch (l.type) {
      case LayerType::kConv2d:
        for (std::uint32_t oc = 0; oc < o.channels; ++oc)
          for (std::uint32_t oy = 0; oy < o.height; ++oy)
            for (std::uint32_t ox = 0; ox < o.width; ++ox) {
              double acc = l.bias[oc];
              for (std::uint32_t c = 0; c < s.channels; ++c)
                for (std::uint32_t ky = 0; ky < l.kernel; ++ky)
                  for (std::uint32_t kx = 0; kx < l.kernel; ++kx) {
                    const int iy = static_cast<int>(oy + ky) - static_cast<int>(l.padding);
                    const int ix = static_cast<int>(ox + kx) - static_cast<int>(l.padding);
                    if (iy < 0 || ix < 0 || iy >= static_cast<int>(s.height) || ix >= static_cast<int>(s.width)) continue;
                    acc += static_cast<double>(l.weights[((oc * s.channels + c) * l.kernel + ky) * l.kernel + kx]) *
                           x[(c * s.height + static_cast<std::uint32_t>(iy)) * s.width + static_cast<std::uint32_t>(ix)];
                  }
              y[(oc * o.height + oy) * o.width + ox] = acc;
            }
        break;
      case LayerType::kDense:
        for (std::uint32_t k = 0; k < l.out_features; ++k) {
          double acc = l.bias[k];
          for (std::uint32_t i2 = 0; i2 < l.in_features; ++i2) acc += static_cast<double>(l.weights[k * l.in_features + i2]) * x[i2];
          y[k] = acc;
        }
        break;
      case LayerType::kMaxPool2d:
        for (std::uint32_t c = 0; c < o.channels; ++c)
          for (std::uint32_t oy = 0; oy < o.height; ++oy)
            for (std::uint32_t ox = 0; ox < o.width; ++ox) {
              double m = -1e300;
              for (std::uint32_t ky = 0; ky < l.pool_size; ++ky)
                for (std::uint32_t kx = 0; kx < l.pool_size; ++kx)
                  m = std::max(m, x[(c * s.height + oy * l.pool_stride + ky) * s.width + ox * l.pool_stride + kx]);
              y[(c * o.height + oy) * o.width + ox] = m;
            }
        break;
      case LayerType::kUpsample:
        for (std::uint32_t c = 0; c < o.channels; ++c)
          for (std::uint32_t oy = 0; oy < o.height; ++oy)
            for (std::uint32_t ox = 0; ox < o.width; ++ox)
              y[(c * o.height + oy) * o.width + ox] = x[(c * s.height + oy / l.factor) * s.width + ox / l.factor];
        break;
      case LayerType::kActivation:
        for (std::size_t k = 0; k < y.size(); ++k) y[k] = activation_value(l.activation, l.alpha, x[k]);
        break;
      case LayerType::kChannelAffine:
        for (std::size_t k = 0; k < y.size(); ++k) {
          const std::size_t c = k / (o.height * o.width);
          y[k] = x[k] * static_cast<double>(l.weights[c]) + static_cast<double>(l.bias[c]);
        }
        break;
    }
    x = y;
    s = o;
  }
  return x;
}

std::vector<double> image_to_input(const std::vector<std::uint8_t>& img) {
  std::vector<double> x(3 * 28 * 28);
  for (std::uint32_t c = 0; c < 3; ++c)
    for (std::uint32_t p = 0; p < 28 * 28; ++p) x[c * 784 + p] = static_cast<double>(static_cast<float>(img[p * 3 + c]) * (1.0f / 255.0f));
  return x;
}

struct Loaded {
  AlignedModel bytes;
  rbd::Model model{};
  std::vector<std::uint32_t> arena;
  rbd::Predictor predictor;
  explicit Loaded(const std::string& file) : bytes(file) {
    rbd::ModelCheck why{};
    const rbd::Status st = rbd::load_model(bytes.data(), bytes.size, &model, &why);
    EXPECT_EQ(st, rbd::Status::kOk) << why.reason << " (network " << why.network << ", layer " << why.layer << ")";
    arena.assign(rbd::required_arena_bytes(model) / 4 + 64, 0xA5A5A5A5u);
    EXPECT_EQ(predictor.init(model, arena.data(), rbd::required_arena_bytes(model)), rbd::Status::kOk);
  }
};

std::vector<std::vector<std::uint8_t>> calibration_frames() {
  std::vector<std::vector<std::uint8_t>> frames;
  for (std::uint32_t k = 0; k < 16; ++k) frames.push_back(rbd_test::synthetic_frame(k));
  return frames;
}

TEST(Model, FloatEncoderAndDecoderMatchDoubleReference) {
  const ModelSpec spec = rbd_test::paper_size_spec(1);
  Loaded m(build_f32_model(spec));
  double max_latent_err = 0.0;
  int max_pixel_err = 0;
  for (std::uint32_t k = 0; k < 8; ++k) {
    const std::vector<std::uint8_t> img = rbd_test::synthetic_frame(k);
    float z[6];
    rbd::Mat3 R{};
    ASSERT_EQ(m.predictor.encode(img.data(), img.size(), &R, z), rbd::Status::kOk);
    const std::vector<double> ref = reference_forward(spec.encoder, image_to_input(img));
    for (int i = 0; i < 6; ++i) {
      max_latent_err = std::max(max_latent_err, std::fabs(z[i] - ref[static_cast<std::size_t>(i)]) / (1.0 + std::fabs(ref[static_cast<std::size_t>(i)])));
    }
    std::vector<std::uint8_t> decoded(28 * 28 * 3);
    ASSERT_EQ(m.predictor.decode(R, decoded.data(), decoded.size()), rbd::Status::kOk);
    const std::vector<double> x = {R.m[0][0], R.m[1][0], R.m[2][0], R.m[0][1], R.m[1][1], R.m[2][1]};
    const std::vector<double> dref = reference_forward(*spec.decoder, x);
    for (std::uint32_t c = 0; c < 3; ++c)
      for (std::uint32_t p = 0; p < 784; ++p) {
        const double v = std::clamp(std::round(255.0 * dref[c * 784 + p]), 0.0, 255.0);
        max_pixel_err = std::max(max_pixel_err, std::abs(static_cast<int>(decoded[p * 3 + c]) - static_cast<int>(v)));
      }
  }
  std::cout << "float runtime vs double reference: max latent error " << max_latent_err << ", max pixel error "
            << max_pixel_err << "\n";
  EXPECT_LT(max_latent_err, 1e-5);
  EXPECT_LE(max_pixel_err, 1);  // rounding of values within 1e-5 of a half
}

// Independent integer reference of the int8 model, read straight from the file.
std::vector<std::int32_t> reference_int8(const rbd::schema::Network* net, std::vector<std::int32_t> x) {
  rbd::schema::Shape s = *net->input_shape();
  std::int32_t zp = net->input_quant()->zero_point();
  auto requant = [](std::int64_t acc, std::int64_t m, int shift, std::int32_t z) {
    const std::int64_t prod = acc * m;
    // floor((prod + 2^(shift-1)) / 2^shift) without relying on >> of negatives.
    const std::int64_t num = prod + (std::int64_t{1} << (shift - 1));
    const std::int64_t den = std::int64_t{1} << shift;
    std::int64_t q = num / den;
    if ((num % den != 0) && (num < 0)) --q;
    return static_cast<std::int32_t>(std::clamp<std::int64_t>(q + z, -128, 127));
  };
  for (const rbd::schema::Layer* l : *net->layers()) {
    const rbd::schema::Shape& o = *l->output_shape();
    std::vector<std::int32_t> y(o.channels() * o.height() * o.width());
    const std::int32_t zo = l->output_quant() ? l->output_quant()->zero_point() : 0;
    if (const auto* c = l->params_as_Conv2d()) {
      const int k = static_cast<int>(c->kernel()), pad = static_cast<int>(c->padding());
      for (std::uint32_t oc = 0; oc < o.channels(); ++oc)
        for (std::uint32_t oy = 0; oy < o.height(); ++oy)
          for (std::uint32_t ox = 0; ox < o.width(); ++ox) {
            std::int64_t acc = c->bias_i32()->Get(oc);
            for (std::uint32_t ic = 0; ic < s.channels(); ++ic)
              for (int ky = 0; ky < k; ++ky)
                for (int kx = 0; kx < k; ++kx) {
                  const int iy = static_cast<int>(oy) + ky - pad, ix = static_cast<int>(ox) + kx - pad;
                  if (iy < 0 || ix < 0 || iy >= static_cast<int>(s.height()) || ix >= static_cast<int>(s.width())) continue;
                  acc += static_cast<std::int64_t>(c->weights_i8()->Get(static_cast<flatbuffers::uoffset_t>(((oc * s.channels() + ic) * static_cast<std::uint32_t>(k) + static_cast<std::uint32_t>(ky)) * static_cast<std::uint32_t>(k) + static_cast<std::uint32_t>(kx)))) *
                         (x[(ic * s.height() + static_cast<std::uint32_t>(iy)) * s.width() + static_cast<std::uint32_t>(ix)] - zp);
                }
            y[(oc * o.height() + oy) * o.width() + ox] = requant(acc, c->multiplier()->Get(oc), c->shift()->Get(oc), zo);
          }
    } else if (const auto* d = l->params_as_Dense()) {
      for (std::uint32_t k = 0; k < d->out_features(); ++k) {
        std::int64_t acc = d->bias_i32()->Get(k);
        for (std::uint32_t i = 0; i < d->in_features(); ++i)
          acc += static_cast<std::int64_t>(d->weights_i8()->Get(k * d->in_features() + i)) * (x[i] - zp);
        // A float-output layer (the encoder's last) returns the accumulator itself.
        y[k] = d->dequantize_scale() ? static_cast<std::int32_t>(acc) : requant(acc, d->multiplier()->Get(k), d->shift()->Get(k), zo);
      }
    } else if (const auto* p = l->params_as_MaxPool2d()) {
      for (std::uint32_t c = 0; c < o.channels(); ++c)
        for (std::uint32_t oy = 0; oy < o.height(); ++oy)
          for (std::uint32_t ox = 0; ox < o.width(); ++ox) {
            std::int32_t m = -1000;
            for (std::uint32_t ky = 0; ky < p->size(); ++ky)
              for (std::uint32_t kx = 0; kx < p->size(); ++kx)
                m = std::max(m, x[(c * s.height() + oy * p->stride() + ky) * s.width() + ox * p->stride() + kx]);
            y[(c * o.height() + oy) * o.width() + ox] = m;
          }
    } else if (const auto* u = l->params_as_Upsample()) {
      const std::uint32_t f = u->factor();
      for (std::uint32_t c = 0; c < o.channels(); ++c)
        for (std::uint32_t oy = 0; oy < o.height(); ++oy)
          for (std::uint32_t ox = 0; ox < o.width(); ++ox)
            y[(c * o.height() + oy) * o.width() + ox] = x[(c * s.height() + oy / f) * s.width() + ox / f];
    } else if (const auto* a = l->params_as_Activation()) {
      for (std::size_t i = 0; i < y.size(); ++i) y[i] = a->table_i8()->Get(static_cast<flatbuffers::uoffset_t>(x[i] + 128));
    } else if (const auto* f = l->params_as_ChannelAffine()) {
      for (std::size_t i = 0; i < y.size(); ++i) {
        const auto c = static_cast<flatbuffers::uoffset_t>(i / (o.height() * o.width()));
        y[i] = requant(f->bias_i32()->Get(c) + static_cast<std::int64_t>(f->weights_i8()->Get(c)) * (x[i] - zp),
                       f->multiplier()->Get(c), f->shift()->Get(c), zo);
      }
    }
    x = y;
    s = o;
    zp = zo;
  }
  return x;
}

TEST(Model, Int8KernelsMatchAnIndependentIntegerReference) {
  const ModelSpec spec = rbd_test::paper_size_spec(2);
  const std::string f32 = build_f32_model(spec);
  const Calibration cal = calibrate(f32, calibration_frames());
  Loaded m(build_int8_model(spec, cal));
  const auto* root = rbd::schema::GetModel(m.bytes.data());
  for (std::uint32_t k = 20; k < 24; ++k) {
    const std::vector<std::uint8_t> img = rbd_test::synthetic_frame(k);
    std::vector<std::int32_t> x(3 * 784);
    for (std::uint32_t c = 0; c < 3; ++c)
      for (std::uint32_t p = 0; p < 784; ++p) x[c * 784 + p] = static_cast<std::int32_t>(img[p * 3 + c]) - 128;
    const std::vector<std::int32_t> ref = reference_int8(root->encoder(), x);
    const auto* last = root->encoder()->layers()->Get(root->encoder()->layers()->size() - 1);
    float z[6];
    rbd::Mat3 R{};
    const rbd::Status st = m.predictor.encode(img.data(), img.size(), &R, z);
    ASSERT_TRUE(st == rbd::Status::kOk || st == rbd::Status::kParallelVectors) << rbd::status_name(st);
    const auto* scale = last->params_as_Dense()->dequantize_scale();
    ASSERT_NE(scale, nullptr) << "the exporter writes a float latent by default";
    for (int i = 0; i < 6; ++i) {
      const float expected = static_cast<float>(ref[static_cast<std::size_t>(i)]) * scale->Get(static_cast<flatbuffers::uoffset_t>(i));
      EXPECT_EQ(z[i], expected) << "latent " << i;
    }
  }
  // The int8 decoder, from a quantised rotation, against the same reference.
  const rbd::Mat3 R = rbd::quat_to_matrix({0.5f, 0.5f, -0.5f, 0.5f});
  const float cols[6] = {R.m[0][0], R.m[1][0], R.m[2][0], R.m[0][1], R.m[1][1], R.m[2][1]};
  const rbd::schema::Quant* dq = root->decoder()->input_quant();
  std::vector<std::int32_t> x(6);
  for (int i = 0; i < 6; ++i) {
    x[static_cast<std::size_t>(i)] = std::clamp(static_cast<std::int32_t>(std::lround(cols[i] / dq->scale())) + dq->zero_point(), -128, 127);
  }
  const std::vector<std::int32_t> ref = reference_int8(root->decoder(), x);
  const auto* last = root->decoder()->layers()->Get(root->decoder()->layers()->size() - 1);
  std::vector<std::uint8_t> img(28 * 28 * 3);
  ASSERT_EQ(m.predictor.decode(R, img.data(), img.size()), rbd::Status::kOk);
  int mismatches = 0;
  for (std::uint32_t c = 0; c < 3; ++c)
    for (std::uint32_t p = 0; p < 784; ++p) {
      const float v = last->output_quant()->scale() * static_cast<float>(ref[c * 784 + p] - last->output_quant()->zero_point());
      const long expected = std::clamp(std::lround(255.0f * v), 0L, 255L);
      mismatches += img[p * 3 + c] != expected ? 1 : 0;
    }
  EXPECT_EQ(mismatches, 0);
}

// rbd::set_kernel_choice: every choice (the portable kernels, AVX2 with and
// without AVX-VNNI) gives the automatic choice's bits (the AVX-512 ones on
// a CPU that has them), int8 and float32, encoder and decoder; the choice
// is process-wide and is restored.
TEST(Model, KernelChoiceGivesTheSameBits) {
  const ModelSpec spec = rbd_test::paper_size_spec(2);
  const std::string f32 = build_f32_model(spec);
  Loaded i8(build_int8_model(spec, calibrate(f32, calibration_frames())));
  Loaded fl(f32);
  ASSERT_EQ(rbd::kernel_choice(), rbd::KernelChoice::kAuto);
  for (Loaded* m : {&i8, &fl}) {
    for (std::uint32_t k = 30; k < 34; ++k) {
      const std::vector<std::uint8_t> img = rbd_test::synthetic_frame(k);
      rbd::Mat3 R_auto{};
      std::vector<std::uint8_t> dec_auto(img.size());
      ASSERT_EQ(m->predictor.encode(img.data(), img.size(), &R_auto), rbd::Status::kOk);
      ASSERT_EQ(m->predictor.decode(R_auto, dec_auto.data(), dec_auto.size()), rbd::Status::kOk);
      for (rbd::KernelChoice choice :
           {rbd::KernelChoice::kPortable, rbd::KernelChoice::kNoAvx512, rbd::KernelChoice::kAvx2}) {
        rbd::Mat3 R_other{};
        std::vector<std::uint8_t> dec_other(img.size());
        rbd::set_kernel_choice(choice);
        EXPECT_EQ(rbd::kernel_choice(), choice);
        const rbd::Status st = m->predictor.encode(img.data(), img.size(), &R_other);
        const rbd::Status sd = m->predictor.decode(R_auto, dec_other.data(), dec_other.size());
        rbd::set_kernel_choice(rbd::KernelChoice::kAuto);
        ASSERT_EQ(st, rbd::Status::kOk);
        ASSERT_EQ(sd, rbd::Status::kOk);
        EXPECT_EQ(std::memcmp(&R_auto, &R_other, sizeof R_auto), 0) << k << ", choice " << static_cast<int>(choice);
        EXPECT_EQ(dec_auto, dec_other) << k << ", choice " << static_cast<int>(choice);
      }
    }
  }
}

TEST(Model, SizesArenaAndAccounting) {
  const ModelSpec spec = rbd_test::paper_size_spec(3);
  const std::string f32 = build_f32_model(spec);
  const std::string i8 = build_int8_model(spec, calibrate(f32, calibration_frames()));
  const double ratio = static_cast<double>(i8.size()) / static_cast<double>(f32.size());
  for (const std::string* file : {&f32, &i8}) {
    Loaded m(*file);
    const std::size_t required = rbd::required_arena_bytes(m.model);
    std::cout << (file == &f32 ? "float32" : "int8") << " model: " << file->size() << " bytes, arena " << required
              << " bytes, encoder " << m.model.encoder.macs << " MACs, " << m.model.encoder.parameters
              << " parameters; decoder " << m.model.decoder.macs << " MACs\n";
    // Nothing used before a call; after encode + decode exactly the planned bytes.
    EXPECT_EQ(m.predictor.arena_used_bytes(), 0u);
    const std::vector<std::uint8_t> img = rbd_test::synthetic_frame(1);
    rbd::Mat3 R = rbd::identity();
    (void)m.predictor.encode(img.data(), img.size(), &R);
    std::vector<std::uint8_t> out(img.size());
    ASSERT_EQ(m.predictor.decode(rbd::identity(), out.data(), out.size()), rbd::Status::kOk);
    EXPECT_EQ(m.predictor.arena_used_bytes(), required);
    // The guard words after the arena were not touched.
    for (std::size_t w = required / 4; w < m.arena.size(); ++w) ASSERT_EQ(m.arena[w], 0xA5A5A5A5u);
    // One byte short is refused.
    rbd::Predictor p;
    EXPECT_EQ(p.init(m.model, m.arena.data(), required - 1), rbd::Status::kArenaTooSmall);
    if (file == &i8) {
      EXPECT_LE(required, 32u * 1024u) << "int8 arena of the paper-size encoder + decoder";
    }
  }
  std::cout << "int8 / float32 file size = " << ratio << "\n";
  EXPECT_LE(ratio, 0.30);
  // The paper's encoder: about 2.7 M multiply-accumulates and 89 k parameters per frame.
  const Loaded m(f32);
  EXPECT_EQ(m.model.encoder.macs, 292032u + 1327104u + 460800u + 589824u + 61440u + 10080u + 504u);
  EXPECT_EQ(m.model.encoder.parameters, 88890u);
}

TEST(Model, DegenerateInputsGiveDocumentedStatuses) {
  const ModelSpec spec = rbd_test::paper_size_spec(4, /*with_decoder=*/false);
  Loaded m(build_f32_model(spec));
  const std::vector<std::uint8_t> img = rbd_test::synthetic_frame(3);
  rbd::Mat3 R{};
  EXPECT_EQ(m.predictor.encode(img.data(), img.size() - 1, &R), rbd::Status::kImageMismatch);
  EXPECT_EQ(m.predictor.encode(nullptr, img.size(), &R), rbd::Status::kInvalidArgument);
  rbd::EstimatedState s{};
  // Identical frames: exactly zero angular velocity and momentum.
  ASSERT_EQ(m.predictor.estimate_state(img.data(), img.data(), img.size(), &s), rbd::Status::kOk);
  EXPECT_EQ(s.omega_body.x, 0.0f);
  EXPECT_EQ(s.omega_body.y, 0.0f);
  EXPECT_EQ(s.omega_body.z, 0.0f);
  EXPECT_EQ(s.pi_body.x, 0.0f);
  std::vector<std::uint8_t> out(img.size());
  EXPECT_EQ(m.predictor.decode(R, out.data(), out.size()), rbd::Status::kNoDecoder);
  rbd::Predictor fresh;
  EXPECT_EQ(fresh.encode(img.data(), img.size(), &R), rbd::Status::kNotInitialised);
  rbd::RigidBodyState future[4];
  EXPECT_EQ(m.predictor.rollout(s.state(), 5, future, 4), rbd::Status::kBufferTooSmall);
  // A rollout from the estimate uses the model's J, dt and sub-steps.
  const rbd::RigidBodyState start{{1.0f, 0.0f, 0.0f, 0.0f}, {10.0f, 20.0f, 30.0f}};
  ASSERT_EQ(m.predictor.rollout(start, 4, future, 4), rbd::Status::kOk);
  rbd::RigidBodyState direct[4];
  ASSERT_EQ(rbd::rollout(start, m.model.inertia, {1e-3f, 1}, 4, direct, 4), rbd::Status::kOk);
  EXPECT_EQ(std::memcmp(future, direct, sizeof future), 0);
}

TEST(Model, CApiGivesTheSameBits) {
  const ModelSpec spec = rbd_test::paper_size_spec(5);
  const std::string f32 = build_f32_model(spec);
  Loaded m(f32);
  rbd_model cm;
  ASSERT_EQ(rbd_model_load(&cm, m.bytes.data(), m.bytes.size), 0);
  EXPECT_EQ(rbd_required_arena_bytes(&cm), rbd::required_arena_bytes(m.model));
  std::vector<std::uint32_t> arena(rbd_required_arena_bytes(&cm) / 4);
  rbd_predictor cp;
  ASSERT_EQ(rbd_predictor_init(&cp, &cm, arena.data(), arena.size() * 4), 0);
  const std::vector<std::uint8_t> a = rbd_test::synthetic_frame(7);
  const std::vector<std::uint8_t> b = rbd_test::synthetic_frame(8);
  rbd_estimate ce;
  ASSERT_EQ(rbd_estimate_state(&cp, a.data(), b.data(), a.size(), &ce), 0);
  rbd::EstimatedState s{};
  ASSERT_EQ(m.predictor.estimate_state(a.data(), b.data(), a.size(), &s), rbd::Status::kOk);
  EXPECT_EQ(ce.omega[0], s.omega_body.x);
  EXPECT_EQ(ce.pi[2], s.pi_body.z);
  EXPECT_EQ(ce.q[0], s.inertial_q_body.w);
  rbd_state start = {{ce.q[0], ce.q[1], ce.q[2], ce.q[3]}, {ce.pi[0], ce.pi[1], ce.pi[2]}};
  std::vector<rbd_state> cfuture(40);
  ASSERT_EQ(rbd_rollout(&cp, &start, 40, cfuture.data(), 40), 0);  // crosses the 16-state chunks
  std::vector<rbd::RigidBodyState> future(40);
  ASSERT_EQ(m.predictor.rollout(s.state(), 40, future.data(), 40), rbd::Status::kOk);
  for (int i = 0; i < 40; ++i) {
    EXPECT_EQ(cfuture[static_cast<std::size_t>(i)].q[1], future[static_cast<std::size_t>(i)].inertial_q_body.x) << i;
    EXPECT_EQ(cfuture[static_cast<std::size_t>(i)].pi[0], future[static_cast<std::size_t>(i)].pi_body.x) << i;
  }
  // Above the step limit both APIs refuse, before writing anything (the
  // buffers are not that large: nothing may be written).
  const std::uint32_t too_many = rbd::kMaxRolloutSteps + 1u;
  EXPECT_EQ(m.predictor.rollout(s.state(), too_many, future.data(), too_many), rbd::Status::kInvalidArgument);
  EXPECT_EQ(rbd_rollout(&cp, &start, too_many, cfuture.data(), too_many),
            static_cast<int>(rbd::Status::kInvalidArgument));
  // The encoder and the fitted state from 5 frames give the C++ API's bits.
  std::vector<float> seen_c;
  std::vector<rbd::Mat3> seen;
  for (int f = 0; f < 5; ++f) {
    const std::vector<std::uint8_t> frame = rbd_test::synthetic_frame(20 + f);
    float R[9];
    ASSERT_EQ(rbd_encode(&cp, frame.data(), frame.size(), R), 0);
    rbd::Mat3 M{};
    ASSERT_EQ(m.predictor.encode(frame.data(), frame.size(), &M), rbd::Status::kOk);
    EXPECT_EQ(std::memcmp(R, &M, sizeof R), 0) << f;
    seen_c.insert(seen_c.end(), R, R + 9);
    seen.push_back(M);
  }
  rbd_estimate fitted_c;
  ASSERT_EQ(rbd_estimate_state_fitted(&cp, seen_c.data(), 5, &fitted_c), 0);
  rbd::EstimatedState fitted{};
  ASSERT_EQ(m.predictor.estimate_state_fitted(seen.data(), 5, &fitted), rbd::Status::kOk);
  EXPECT_EQ(std::memcmp(fitted_c.q, &fitted.inertial_q_body, sizeof fitted_c.q), 0);
  EXPECT_EQ(std::memcmp(fitted_c.pi, &fitted.pi_body, sizeof fitted_c.pi), 0);
  EXPECT_EQ(std::memcmp(fitted_c.omega, &fitted.omega_body, sizeof fitted_c.omega), 0);
  EXPECT_EQ(rbd_estimate_state_fitted(&cp, seen_c.data(), RBD_C_MAX_FIT_FRAMES + 1u, &fitted_c),
            static_cast<int>(rbd::Status::kInvalidArgument));
  EXPECT_EQ(rbd_estimate_state_fitted(&cp, seen_c.data(), 2, &fitted_c), static_cast<int>(rbd::Status::kInvalidArgument));
  std::vector<std::uint8_t> img1(a.size()), img2(a.size());
  ASSERT_EQ(rbd_decode(&cp, ce.R, img1.data(), img1.size()), 0);
  ASSERT_EQ(m.predictor.decode(s.inertial_R_body, img2.data(), img2.size()), rbd::Status::kOk);
  EXPECT_EQ(img1, img2);
  EXPECT_STREQ(rbd_status_name(20), "image_mismatch");
  EXPECT_NE(rbd_model_load(&cm, m.bytes.data(), 7), 0);
}

// The predictor's filter calls are encode() then the tracker
// (rbd/attitude_tracker.h), with the model's J and integrator, bit for bit;
// its state and prediction are the tracker's estimate and its rollout. A
// still scene (one frame repeated) is acquired at rate zero.
TEST(Model, FilterCallsAreEncodeThenTheTracker) {
  const ModelSpec spec = rbd_test::paper_size_spec(5);
  Loaded m(build_f32_model(spec));
  rbd::TrackerConfig config = rbd::default_tracker_config();
  config.acquire_frames = 3;
  rbd::AttitudeTracker via_predictor{}, direct{};
  rbd::EstimatedState state{};
  rbd::Predictor idle;
  EXPECT_EQ(idle.filter_init(config, &via_predictor), rbd::Status::kNotInitialised);
  ASSERT_EQ(m.predictor.filter_init(config, &via_predictor), rbd::Status::kOk);
  ASSERT_EQ(rbd::tracker_init(config, &direct), rbd::Status::kOk);
  EXPECT_EQ(m.predictor.filter_state(via_predictor, &state), rbd::Status::kNotInitialised);
  const std::vector<std::uint8_t> still = rbd_test::synthetic_frame(7);
  for (int f = 0; f < 8; ++f) {
    const std::vector<std::uint8_t> frame = f < 5 ? still : rbd_test::synthetic_frame(30 + f);
    if (f == 6) {
      ASSERT_EQ(m.predictor.filter_skip(config, &via_predictor), rbd::Status::kOk);
      ASSERT_EQ(rbd::tracker_miss(m.model.inertia, m.model.integrator, config, &direct), rbd::Status::kOk);
      continue;
    }
    rbd::FilterInnovation a{}, b{};
    ASSERT_EQ(m.predictor.filter_update(frame.data(), frame.size(), config, &via_predictor, &a), rbd::Status::kOk) << f;
    rbd::Mat3 R{};
    ASSERT_EQ(m.predictor.encode(frame.data(), frame.size(), &R), rbd::Status::kOk);
    ASSERT_EQ(rbd::tracker_measure(R, m.model.inertia, m.model.integrator, config, &direct, &b), rbd::Status::kOk);
    EXPECT_EQ(a.accepted, b.accepted) << f;
    EXPECT_EQ(std::memcmp(&a.a, &b.a, sizeof a.a), 0) << f;
    ASSERT_EQ(via_predictor.acquired, direct.acquired) << f;
    EXPECT_EQ(via_predictor.history_count, direct.history_count) << f;
    EXPECT_EQ(std::memcmp(&via_predictor.filter.estimate, &direct.filter.estimate, sizeof direct.filter.estimate), 0);
    EXPECT_EQ(std::memcmp(via_predictor.filter.P, direct.filter.P, sizeof direct.filter.P), 0);
    if (f == 2) {
      ASSERT_TRUE(direct.acquired);  // three identical attitudes: the fit's rate is zero
    }
  }
  ASSERT_EQ(m.predictor.filter_state(via_predictor, &state), rbd::Status::kOk);
  EXPECT_EQ(std::memcmp(&state.inertial_q_body, &direct.filter.estimate.inertial_q_body, sizeof state.inertial_q_body), 0);
  EXPECT_EQ(std::memcmp(&state.pi_body, &direct.filter.estimate.pi_body, sizeof state.pi_body), 0);
  std::vector<rbd::RigidBodyState> a(10), b(10);
  ASSERT_EQ(m.predictor.filter_predict(via_predictor, 10, a.data(), 10), rbd::Status::kOk);
  ASSERT_EQ(m.predictor.rollout(state.state(), 10, b.data(), 10), rbd::Status::kOk);
  EXPECT_EQ(std::memcmp(a.data(), b.data(), 10 * sizeof(rbd::RigidBodyState)), 0);
  // The C API: the same bits.
  rbd_model cm;
  ASSERT_EQ(rbd_model_load(&cm, m.bytes.data(), m.bytes.size), 0);
  std::vector<std::uint32_t> arena(rbd_required_arena_bytes(&cm) / 4);
  rbd_predictor cp;
  ASSERT_EQ(rbd_predictor_init(&cp, &cm, arena.data(), arena.size() * 4), 0);
  rbd_tracker_config cc = rbd_tracker_default_config();
  EXPECT_EQ(cc.acquire_frames, rbd::default_tracker_config().acquire_frames);
  EXPECT_EQ(cc.measurement_sigma, rbd::default_tracker_config().noise.measurement_sigma);
  cc.acquire_frames = 3;
  static rbd_tracker ct;
  ASSERT_EQ(rbd_filter_init(&cp, &cc, &ct), 0);
  rbd_estimate ce;
  EXPECT_EQ(rbd_filter_state(&cp, &ct, &ce), static_cast<int>(rbd::Status::kNotInitialised));
  for (int f = 0; f < 8; ++f) {
    const std::vector<std::uint8_t> frame = f < 5 ? still : rbd_test::synthetic_frame(30 + f);
    int accepted = -1;
    ASSERT_EQ(f == 6 ? rbd_filter_skip(&cp, &cc, &ct) : rbd_filter_update(&cp, &cc, &ct, frame.data(), frame.size(), &accepted),
              0) << f;
    if (f != 6) {
      EXPECT_TRUE(accepted == 0 || accepted == 1);
    }
  }
  ASSERT_EQ(rbd_filter_state(&cp, &ct, &ce), 0);
  EXPECT_EQ(std::memcmp(ce.q, &state.inertial_q_body, sizeof ce.q), 0);
  EXPECT_EQ(std::memcmp(ce.pi, &state.pi_body, sizeof ce.pi), 0);
  std::vector<rbd_state> cfuture(10);
  ASSERT_EQ(rbd_filter_predict(&cp, &ct, 10, cfuture.data(), 10), 0);
  for (int i = 0; i < 10; ++i) {
    EXPECT_EQ(std::memcmp(cfuture[static_cast<std::size_t>(i)].q, &a[static_cast<std::size_t>(i)].inertial_q_body,
                          sizeof cfuture[0].q), 0) << i;
  }
  EXPECT_EQ(rbd_filter_update(&cp, &cc, nullptr, still.data(), still.size(), nullptr),
            static_cast<int>(rbd::Status::kInvalidArgument));
  EXPECT_EQ(m.predictor.filter_update(still.data(), still.size(), config, nullptr), rbd::Status::kInvalidArgument);
  EXPECT_EQ(m.predictor.filter_update(still.data(), 3, config, &via_predictor), rbd::Status::kImageMismatch);
  EXPECT_EQ(m.predictor.filter_state(via_predictor, nullptr), rbd::Status::kInvalidArgument);
}

// Version 2's attitude noise: read back into Model::measurement_sigma, the
// predictor's tracker configuration and the C API's; a version 1 file (none)
// still loads, with the defaults; a noise out of range is refused.
TEST(ModelFile, AttitudeNoiseIsReadAndVersion1FilesStillLoad) {
  ModelSpec spec = rbd_test::paper_size_spec(5);
  spec.attitude_noise = AttitudeNoiseSpec{0.05f, 1200, 20};
  const std::string with_noise = build_f32_model(spec);
  {
    Loaded m(with_noise);
    EXPECT_EQ(rbd::schema::GetModel(m.bytes.data())->format_version(), rbd::kModelFormatVersion);
    EXPECT_EQ(m.model.measurement_sigma, 0.05f);
    const rbd::TrackerConfig c = m.predictor.tracker_config();
    EXPECT_EQ(c.noise.measurement_sigma, 0.05f);
    EXPECT_EQ(c.noise.gate, rbd::default_tracker_config().noise.gate);
    EXPECT_EQ(c.acquire_frames, rbd::default_tracker_config().acquire_frames);
    rbd_model cm;
    ASSERT_EQ(rbd_model_load(&cm, m.bytes.data(), m.bytes.size), 0);
    std::vector<std::uint32_t> arena(rbd_required_arena_bytes(&cm) / 4);
    rbd_predictor cp;
    ASSERT_EQ(rbd_predictor_init(&cp, &cm, arena.data(), arena.size() * 4), 0);
    EXPECT_EQ(rbd_tracker_model_config(&cp).measurement_sigma, 0.05f);
    EXPECT_EQ(rbd_tracker_model_config(nullptr).measurement_sigma, rbd::default_tracker_config().noise.measurement_sigma);
  }
  spec.attitude_noise.reset();
  {
    AlignedModel v1(build_f32_model(spec));
    rbd::schema::GetMutableModel(v1.data())->mutate_format_version(1);
    rbd::Model model{};
    ASSERT_EQ(rbd::load_model(v1.data(), v1.size, &model), rbd::Status::kOk);
    EXPECT_EQ(model.measurement_sigma, 0.0f);
    std::vector<std::uint32_t> arena(rbd::required_arena_bytes(model) / 4 + 1);
    rbd::Predictor p;
    ASSERT_EQ(p.init(model, arena.data(), arena.size() * 4), rbd::Status::kOk);
    EXPECT_EQ(p.tracker_config().noise.measurement_sigma, rbd::default_tracker_config().noise.measurement_sigma);
  }
  auto mutated = [&](auto&& change) {
    AlignedModel m(with_noise);
    change(rbd::schema::GetMutableModel(m.data()));
    rbd::Model model{};
    return rbd::load_model(m.data(), m.size, &model);
  };
  EXPECT_EQ(mutated([](rbd::schema::Model* m) { m->mutate_format_version(1); }), rbd::Status::kModelParameters);
  EXPECT_EQ(mutated([](rbd::schema::Model* m) { m->mutate_format_version(0); }), rbd::Status::kModelVersion);
  for (const float bad : {-0.05f, 0.0f, 1.5f, std::nanf(""), INFINITY}) {
    EXPECT_EQ(mutated([bad](rbd::schema::Model* m) { m->mutable_attitude_noise()->mutate_measurement_sigma(bad); }),
              rbd::Status::kModelParameters)
        << bad;
  }
  EXPECT_EQ(mutated([](rbd::schema::Model* m) { m->mutable_attitude_noise()->mutate_residuals(0); }),
            rbd::Status::kModelParameters);
  spec.attitude_noise = AttitudeNoiseSpec{1.5f, 10, 20};
  EXPECT_THROW(build_f32_model(spec), std::invalid_argument);
}

// ---- malformed files ----
rbd::Status load_status(const std::uint8_t* data, std::size_t size) {
  rbd::Model model{};
  return rbd::load_model(data, size, &model);
}

TEST(ModelFile, TruncatedFilesAreRejected) {
  const std::string f32 = build_f32_model(rbd_test::paper_size_spec(6));
  int rejected = 0;
  for (std::size_t n = 0; n < f32.size(); n += (n < 2048 ? 1 : 4999)) {
    AlignedModel cut(f32.substr(0, n));
    const rbd::Status st = load_status(cut.data(), n);
    ASSERT_NE(st, rbd::Status::kOk) << "accepted a file truncated to " << n << " bytes";
    ++rejected;
  }
  EXPECT_GT(rejected, 2000);
}

TEST(ModelFile, BitFlipsNeverCrashAndLoadedModelsStillRun) {
  const std::string i8 = build_int8_model(rbd_test::paper_size_spec(7), calibrate(build_f32_model(rbd_test::paper_size_spec(7)), calibration_frames()));
  std::mt19937_64 rng(9);
  int rejected = 0;
  int accepted = 0;
  const std::vector<std::uint8_t> img = rbd_test::synthetic_frame(2);
  for (int trial = 0; trial < 600; ++trial) {
    AlignedModel m(i8);
    // Flip 1-3 random bits, weighted towards the header and tables (the first 2 KiB).
    const int flips = 1 + static_cast<int>(rng() % 3);
    for (int f = 0; f < flips; ++f) {
      const std::size_t pos = (trial % 2 == 0) ? rng() % std::min<std::size_t>(2048, m.size) : rng() % m.size;
      m.data()[pos] ^= static_cast<std::uint8_t>(1u << (rng() % 8));
    }
    rbd::Model model{};
    if (rbd::load_model(m.data(), m.size, &model) != rbd::Status::kOk) {
      ++rejected;
      continue;
    }
    ++accepted;  // e.g. a flipped weight: still a valid model, it must run safely
    std::vector<std::uint32_t> arena(rbd::required_arena_bytes(model) / 4 + 1);
    rbd::Predictor p;
    ASSERT_EQ(p.init(model, arena.data(), arena.size() * 4), rbd::Status::kOk);
    rbd::Mat3 R{};
    (void)p.encode(img.data(), img.size(), &R);
    std::vector<std::uint8_t> out(img.size());
    (void)p.decode(rbd::identity(), out.data(), out.size());
  }
  std::cout << "bit flips: " << rejected << " files rejected, " << accepted << " still valid and run safely\n";
  EXPECT_GT(rejected, 60);
}

TEST(ModelFile, EachDefectHasItsOwnStatus) {
  const std::string f32 = build_f32_model(rbd_test::paper_size_spec(8));
  auto mutated = [&](auto&& change) {
    AlignedModel m(f32);
    change(rbd::schema::GetMutableModel(m.data()));
    return load_status(m.data(), m.size);
  };
  {
    AlignedModel m(f32);
    EXPECT_EQ(load_status(m.data(), m.size), rbd::Status::kOk);
    m.data()[4] = 'X';  // identifier "RBDM" -> "XBDM"
    EXPECT_EQ(load_status(m.data(), m.size), rbd::Status::kModelIdentifier);
    EXPECT_EQ(load_status(m.data() + 1, m.size - 1), rbd::Status::kModelBufferInvalid);  // misaligned
    EXPECT_EQ(load_status(nullptr, 100), rbd::Status::kModelBufferInvalid);
  }
  EXPECT_EQ(mutated([](rbd::schema::Model* m) { m->mutate_format_version(3); }), rbd::Status::kModelVersion);
  EXPECT_EQ(mutated([](rbd::schema::Model* m) {
              auto* layer = m->mutable_encoder()->mutable_layers()->GetMutableObject(0);
              layer->mutable_output_shape()->mutate_height(27);  // conv1 must give 26
            }),
            rbd::Status::kModelShapes);
  EXPECT_EQ(mutated([](rbd::schema::Model* m) {
              static_cast<rbd::schema::Conv2d*>(m->mutable_encoder()->mutable_layers()->GetMutableObject(0)->mutable_params())
                  ->mutate_in_channels(4);
            }),
            rbd::Status::kModelShapes);
  EXPECT_EQ(mutated([](rbd::schema::Model* m) {
              static_cast<rbd::schema::Dense*>(m->mutable_encoder()->mutable_layers()->GetMutableObject(14)->mutable_params())
                  ->mutable_weights_f32()->Mutate(3, NAN);
            }),
            rbd::Status::kModelParameters);
  EXPECT_EQ(mutated([](rbd::schema::Model* m) { m->mutable_dynamics()->mutable_inertia()->Mutate(0, -1.0f); }),
            rbd::Status::kModelInertia);
  EXPECT_EQ(mutated([](rbd::schema::Model* m) { m->mutable_dynamics()->mutable_inertia_inv()->Mutate(4, 0.5f); }),
            rbd::Status::kModelInertia);
  EXPECT_EQ(mutated([](rbd::schema::Model* m) { m->mutable_dynamics()->mutate_dt(0.0f); }), rbd::Status::kModelIntegrator);
  EXPECT_EQ(mutated([](rbd::schema::Model* m) { m->mutable_image()->mutate_height(2000); }), rbd::Status::kModelLimits);
  EXPECT_EQ(mutated([](rbd::schema::Model* m) { m->mutable_image()->mutate_width(27); }), rbd::Status::kModelShapes);

  const ModelSpec spec = rbd_test::paper_size_spec(8);
  const std::string i8 = build_int8_model(spec, calibrate(f32, calibration_frames()));
  AlignedModel q(i8);
  EXPECT_EQ(load_status(q.data(), q.size), rbd::Status::kOk);
  auto* conv0 = static_cast<rbd::schema::Conv2d*>(rbd::schema::GetMutableModel(q.data())->mutable_encoder()->mutable_layers()->GetMutableObject(0)->mutable_params());
  conv0->mutable_shift()->Mutate(0, 0);
  EXPECT_EQ(load_status(q.data(), q.size), rbd::Status::kModelQuantisation);
  conv0->mutable_shift()->Mutate(0, 20);
  conv0->mutable_multiplier()->Mutate(0, 5);
  EXPECT_EQ(load_status(q.data(), q.size), rbd::Status::kModelQuantisation);
}

// A file with its creation time blanked (two builds differ only there).
std::string without_created_utc(const std::string& file) {
  static const std::regex utc("[0-9]{4}-[0-9]{2}-[0-9]{2}T[0-9]{2}:[0-9]{2}:[0-9]{2}Z");
  return std::regex_replace(file, utc, "YYYY-MM-DDTHH:MM:SSZ");
}

// rbd-requantize's reader: a float32 file reads back into the spec it was
// built from, so that both files it builds again (float32, and int8 from
// the same calibration) are the same bytes, J^-1 included; an int8 file is
// refused.
TEST(ModelFile, FloatFileReadsBackIntoItsSpec) {
  ModelSpec spec = rbd_test::paper_size_spec(5);
  spec.J << 0.31, -0.043, 0.017, -0.043, 0.87, 0.021, 0.017, 0.021, 1.0;  // not diagonal: J^-1 has 9 roundings
  spec.dataset_hash = "fnv1a64:0123456789abcdef";
  spec.checkpoint = "last";
  spec.attitude_noise = AttitudeNoiseSpec{0.07f, 400, 20};
  const std::string f32 = build_f32_model(spec);
  ModelSpec back = spec_from_f32_model(f32);
  ASSERT_TRUE(back.attitude_noise.has_value());
  EXPECT_EQ(back.attitude_noise->measurement_sigma, 0.07f);
  EXPECT_EQ(back.attitude_noise->residuals, 400u);
  EXPECT_EQ(back.body, spec.body);
  EXPECT_EQ(back.run, spec.run);
  EXPECT_EQ(back.dataset_hash, spec.dataset_hash);
  ASSERT_TRUE(back.decoder.has_value());
  EXPECT_EQ(back.decoder->layers.size(), spec.decoder->layers.size());
  back.notes = spec.notes;  // the notes are the caller's to write
  EXPECT_EQ(without_created_utc(build_f32_model(back)), without_created_utc(f32));
  const Calibration cal = calibrate(f32, calibration_frames());
  const std::string i8 = build_int8_model(spec, cal);
  EXPECT_EQ(without_created_utc(build_int8_model(back, cal)), without_created_utc(i8));
  EXPECT_NE(without_created_utc(i8), i8) << "the blanking found the time stamp";
  EXPECT_THROW(spec_from_f32_model(i8), std::invalid_argument);
}

TEST(Quantisation, MultiplierAndRanges) {
  std::int32_t m = 0;
  std::uint32_t s = 0;
  for (double v : {1e-6, 0.0037, 0.5, 0.999999, 1.0, 3.7, 1000.0}) {
    quantize_multiplier(v, &m, &s);
    EXPECT_GE(m, 1 << 30);
    EXPECT_NEAR(static_cast<double>(m) / std::ldexp(1.0, static_cast<int>(s)), v, v * 1e-9);
  }
  EXPECT_THROW(quantize_multiplier(0.0, &m, &s), std::invalid_argument);
  Range r;
  r.add(0.5);
  r.add(2.0);
  const QuantParams q = choose_quant(r);  // widened to [0, 2]
  EXPECT_FLOAT_EQ(q.scale, 2.0f / 255.0f);
  EXPECT_EQ(q.zero_point, -128);
}

TEST(Quantisation, BatchNormFoldingIsExact) {
  rbd_test::WeightStream w(11);
  FloatLayer c = rbd_test::conv(w, 4, 3, 3, 0, "c");
  BatchNorm bn;
  for (int i = 0; i < 4; ++i) {
    bn.gamma.push_back(0.5 + 0.3 * i);
    bn.beta.push_back(-0.2 + 0.1 * i);
    bn.mean.push_back(0.1 * i - 0.15);
    bn.var.push_back(0.2 + 0.5 * i);
  }
  FloatNetwork plain{{4, 5, 5}, {c}};
  FloatLayer folded = c;
  fold_batchnorm_into_next(bn, 25, &folded);
  FloatNetwork fused{{4, 5, 5}, {folded}};
  std::vector<double> x(100), xn(100);
  for (std::size_t i = 0; i < 100; ++i) {
    x[i] = std::sin(0.37 * static_cast<double>(i));
    const std::size_t ch = i / 25;
    xn[i] = bn.gamma[ch] * (x[i] - bn.mean[ch]) / std::sqrt(bn.var[ch] + bn.eps) + bn.beta[ch];
  }
  const std::vector<double> a = reference_forward(plain, xn);
  const std::vector<double> b = reference_forward(fused, x);
  for (std::size_t i = 0; i < a.size(); ++i) EXPECT_NEAR(a[i], b[i], 1e-5);
  FloatLayer padded = rbd_test::conv(w, 4, 3, 3, 1, "p");
  EXPECT_THROW(fold_batchnorm_into_next(bn, 25, &padded), std::invalid_argument);
}

}  // namespace
