// The exporter on a real LibTorch so3 model: the flight runtime's float32
// encoder and decoder reproduce LibTorch's outputs on rendered frames, with
// every BatchNorm folded (or kept as a channel affine) from non-trivial
// running statistics.
#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <cstring>
#include <iostream>

#include "generate.h"
#include "model_import.h"
#include "model_reader.h"
#include "model_builder.h"
#include "model_fixtures.h"
#include "models.h"
#include "rbd/model.h"
#include "rbd/network.h"
#include "rbd/predictor.h"
#include "torch_networks.h"

namespace {

struct Frames {
  rbd::datagen::Dataset data;
  std::int64_t count = 0;
  torch::Tensor images;  // (count, 3, 28, 28) in [0, 1]
};

Frames rendered_frames() {
  rbd::datagen::DatasetConfig cfg;
  cfg.body = "prism";
  cfg.n = 6;
  cfg.steps = 10;
  cfg.seed = 5;
  Frames f{rbd::datagen::generate(cfg), 6 * 11, {}};
  f.images = torch::from_blob(const_cast<std::uint8_t*>(f.data.images.data()), {f.count, 28, 28, 3}, torch::kUInt8)
                 .permute({0, 3, 1, 2})
                 .to(torch::kFloat32)
                 .div(255.0)
                 .contiguous();
  return f;
}

// An so3 model whose BatchNorms are far from the identity: training-mode
// passes give them real running statistics, then their affine parameters
// are perturbed, so that folding has something to fold. In eval mode.
std::shared_ptr<rbd::trainer::SequenceModel> model_with_batchnorm_statistics(std::int64_t encoder_width,
                                                                             const torch::Tensor& images) {
  auto model = rbd::trainer::make_model(rbd::trainer::ModelKind::kSo3, 1e-3, 1, encoder_width);
  model->train();
  torch::NoGradGuard no_grad;
  for (int i = 0; i < 5; ++i) {
    model->decode(model->encode(images));
  }
  for (auto& kv : model->named_parameters()) {
    if (kv.key().find(".bn") != std::string::npos) {
      kv.value().add_(0.2 * torch::randn_like(kv.value()));
    }
  }
  model->eval();
  return model;
}

rbd::exporter::ModelSpec spec_of(rbd::trainer::SequenceModel& model) {
  rbd::exporter::ModelSpec spec;
  spec.encoder = rbd::exporter::torch_encoder_network(model);
  spec.decoder = rbd::exporter::torch_decoder_network(model);
  const torch::Tensor J = model.inertia().to(torch::kFloat64).contiguous();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) spec.J(r, c) = J[r][c].item<double>();
  return spec;
}

void expect_runtime_matches_libtorch(std::int64_t encoder_width) {
  torch::manual_seed(7);
  torch::set_num_threads(1);
  const Frames f = rendered_frames();
  const rbd::datagen::Dataset& data = f.data;
  const std::int64_t frames = f.count;
  auto model = model_with_batchnorm_statistics(encoder_width, f.images);
  torch::NoGradGuard no_grad;
  const torch::Tensor R_torch = model->encode(f.images).contiguous();
  const torch::Tensor img_torch = model->decode(R_torch).contiguous();
  const torch::Tensor J = model->inertia().to(torch::kFloat64).contiguous();
  const rbd::exporter::ModelSpec spec = spec_of(*model);
  const rbd_test::AlignedModel bytes(rbd::exporter::build_f32_model(spec));
  rbd::Model m{};
  ASSERT_EQ(rbd::load_model(bytes.data(), bytes.size, &m), rbd::Status::kOk);
  std::vector<std::uint32_t> arena(rbd::required_arena_bytes(m) / 4 + 1);
  rbd::Predictor predictor;
  ASSERT_EQ(predictor.init(m, arena.data(), arena.size() * 4), rbd::Status::kOk);

  double max_R = 0.0;
  double max_img = 0.0;
  double max_J = 0.0;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) max_J = std::max(max_J, std::fabs(static_cast<double>(m.inertia.J.m[r][c]) - J[r][c].item<double>()));
  std::vector<float> buf0(m.decoder.buffer_elements[0]), buf1(m.decoder.buffer_elements[1]);
  for (std::int64_t k = 0; k < frames; ++k) {
    rbd::Mat3 R{};
    ASSERT_EQ(predictor.encode(data.images.data() + k * 28 * 28 * 3, 28 * 28 * 3, &R), rbd::Status::kOk);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) max_R = std::max(max_R, std::fabs(static_cast<double>(R.m[r][c]) - R_torch[k][r][c].item<double>()));
    for (int c = 0; c < 2; ++c)
      for (int r = 0; r < 3; ++r) buf0[static_cast<std::size_t>(3 * c + r)] = R_torch[k][r][c].item<float>();
    void* const buffers[2] = {buf0.data(), buf1.data()};
    const void* out = nullptr;
    ASSERT_EQ(rbd::run_network(m, rbd::NetworkId::kDecoder, buffers, &out), rbd::Status::kOk);
    const float* y = static_cast<const float*>(out);
    const torch::Tensor ref = img_torch[k].flatten().contiguous();
    for (std::int64_t i = 0; i < ref.numel(); ++i) {
      max_img = std::max(max_img, std::fabs(static_cast<double>(y[i]) - static_cast<double>(ref.data_ptr<float>()[i])));
    }
  }
  std::cout << "runtime float32 vs LibTorch on " << frames << " rendered frames: max |R| difference " << max_R
            << ", max decoder output difference " << max_img << ", max |J| difference " << max_J << "\n";
  EXPECT_LT(max_R, 1e-5);
  EXPECT_LT(max_img, 1e-5);
  EXPECT_LT(max_J, 1e-7);
}

TEST(Export, RuntimeFloatModelMatchesLibTorchOnRenderedFrames) { expect_runtime_matches_libtorch(1); }

// rbd-train --encoder-width 2: the exporter takes the widths from the
// checkpoint's tensors, and the runtime runs the wider encoder unchanged.
TEST(Export, WiderEncoderMatchesLibTorchOnRenderedFrames) {
  auto model = rbd::trainer::make_model(rbd::trainer::ModelKind::kSo3, 1e-3, 1, 2);
  std::int64_t encoder_parameters = 0;
  for (const auto& kv : model->named_parameters()) {
    if (kv.key().rfind("encoder.", 0) == 0) encoder_parameters += kv.value().numel();
  }
  EXPECT_EQ(encoder_parameters, 3 * 32 * 9 + 32 + 32 * 32 * 9 + 32 + 64 + 32 * 64 * 9 + 64 + 64 * 64 * 9 + 64 + 128 +
                                    1024 * 240 + 240 + 480 + 240 * 84 + 84 + 84 * 6 + 6);
  expect_runtime_matches_libtorch(2);
}

// rbd-import's way back: a float32 file read into a fresh LibTorch model
// computes the model it was exported from, in eval mode, with every
// BatchNorm folded in the file made the identity.
TEST(Import, FloatFileBackInLibTorchComputesTheModelItCameFrom) {
  torch::manual_seed(11);
  torch::set_num_threads(1);
  const Frames f = rendered_frames();
  auto original = model_with_batchnorm_statistics(1, f.images);
  const std::string bytes = rbd::exporter::build_f32_model(spec_of(*original));
  const rbd::exporter::ModelSpec spec = rbd::exporter::spec_from_f32_model(bytes);
  ASSERT_EQ(rbd::exporter::trainer_encoder_width(spec), 1);

  auto imported = rbd::trainer::make_model(rbd::trainer::ModelKind::kSo3, 1e-3, 1, 1);
  imported->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor R_want = original->encode(f.images), img_want = original->decode(R_want);
  // A fresh model is far from the original: the comparison below measures the import.
  ASSERT_GT((imported->encode(f.images) - R_want).abs().max().item<double>(), 0.1);
  rbd::exporter::load_spec_into(spec, *imported);
  const double max_R = (imported->encode(f.images) - R_want).abs().max().item<double>();
  const double max_img = (imported->decode(R_want) - img_want).abs().max().item<double>();
  const double max_J = (imported->inertia() - original->inertia()).abs().max().item<double>();
  std::cout << "imported vs original LibTorch model on " << f.count << " frames: max |R| difference " << max_R
            << ", max decoder output difference " << max_img << ", max |J| difference " << max_J << "\n";
  EXPECT_LT(max_R, 1e-5);
  EXPECT_LT(max_img, 1e-5);
  EXPECT_LT(max_J, 1e-6);
}

TEST(Import, RefusesFilesThatAreNotTheTrainersNetworks) {
  torch::manual_seed(12);
  const Frames f = rendered_frames();
  auto original = model_with_batchnorm_statistics(2, f.images);
  const rbd::exporter::ModelSpec spec = spec_of(*original);
  EXPECT_EQ(rbd::exporter::trainer_encoder_width(spec), 2);
  auto width1 = rbd::trainer::make_model(rbd::trainer::ModelKind::kSo3, 1e-3, 1, 1);
  EXPECT_THROW(rbd::exporter::load_spec_into(spec, *width1), std::runtime_error);  // a width-2 encoder

  auto width2 = rbd::trainer::make_model(rbd::trainer::ModelKind::kSo3, 1e-3, 1, 2);
  rbd::exporter::ModelSpec renamed = spec;
  renamed.decoder->layers[2].name = "decoder.dense9";
  EXPECT_THROW(rbd::exporter::load_spec_into(renamed, *width2), std::runtime_error);
  rbd::exporter::ModelSpec missing = spec;
  missing.encoder.layers.erase(missing.encoder.layers.begin() + 12);  // encoder.dense2
  EXPECT_THROW(rbd::exporter::load_spec_into(missing, *width2), std::runtime_error);
  rbd::exporter::ModelSpec no_decoder = spec;
  no_decoder.decoder.reset();
  EXPECT_THROW(rbd::exporter::load_spec_into(no_decoder, *width2), std::runtime_error);
  EXPECT_NO_THROW(rbd::exporter::load_spec_into(spec, *width2));
}

}  // namespace
