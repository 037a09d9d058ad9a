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
#include "model_builder.h"
#include "model_fixtures.h"
#include "models.h"
#include "rbd/model.h"
#include "rbd/network.h"
#include "rbd/predictor.h"
#include "torch_networks.h"

namespace {

void expect_runtime_matches_libtorch(std::int64_t encoder_width) {
  torch::manual_seed(7);
  torch::set_num_threads(1);
  auto model = rbd::trainer::make_model(rbd::trainer::ModelKind::kSo3, 1e-3, 1, encoder_width);
  rbd::datagen::DatasetConfig cfg;
  cfg.body = "prism";
  cfg.n = 6;
  cfg.steps = 10;
  cfg.seed = 5;
  const rbd::datagen::Dataset data = rbd::datagen::generate(cfg);
  const std::int64_t frames = 6 * 11;
  const torch::Tensor images =
      torch::from_blob(const_cast<std::uint8_t*>(data.images.data()), {frames, 28, 28, 3}, torch::kUInt8)
          .permute({0, 3, 1, 2})
          .to(torch::kFloat32)
          .div(255.0)
          .contiguous();
  // Training-mode passes give the BatchNorms real running statistics; then
  // perturb the affine parameters so that folding has something to fold.
  model->train();
  {
    torch::NoGradGuard no_grad;
    for (int i = 0; i < 5; ++i) {
      model->decode(model->encode(images));
    }
    for (auto& kv : model->named_parameters()) {
      if (kv.key().find(".bn") != std::string::npos) {
        kv.value().add_(0.2 * torch::randn_like(kv.value()));
      }
    }
  }
  model->eval();
  torch::NoGradGuard no_grad;
  const torch::Tensor R_torch = model->encode(images).contiguous();
  const torch::Tensor img_torch = model->decode(R_torch).contiguous();

  rbd::exporter::ModelSpec spec;
  spec.encoder = rbd::exporter::torch_encoder_network(*model);
  spec.decoder = rbd::exporter::torch_decoder_network(*model);
  const torch::Tensor J = model->inertia().to(torch::kFloat64).contiguous();
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) spec.J(r, c) = J[r][c].item<double>();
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

}  // namespace
