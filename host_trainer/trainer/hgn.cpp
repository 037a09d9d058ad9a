#include "hgn.h"

#include <torch/nn/functional.h>
#include <torch/torch.h>

#include <tuple>
#include <vector>

namespace rbd::trainer {
namespace F = torch::nn::functional;
using torch::Tensor;

namespace {

// dH/dq (wrt_q) or dH/dp at (q, p); see hamiltonian_vector_field.
Tensor partial_derivative(const HamiltonianFn& H, const Tensor& q, const Tensor& p, bool wrt_q) {
  const bool create_graph = torch::GradMode::is_enabled();
  // Evaluation and validation run under NoGradGuard, yet the dynamics are a
  // gradient: it is taken on a detached copy and the result detached.
  torch::AutoGradMode enable_grad(true);
  Tensor q_in = q, p_in = p;
  Tensor& x = wrt_q ? q_in : p_in;
  // A new node to differentiate at: inside a rollout p depends on the q of
  // the same step, and the gradient at q itself would follow that path too
  // (a total, not the partial derivative).
  x = create_graph && x.requires_grad() ? x.clone() : x.detach().requires_grad_(true);
  const Tensor energy = H(q_in, p_in).sum();  // the states of a batch are independent
  Tensor g = torch::autograd::grad({energy}, {x}, {}, /*retain_graph=*/create_graph, create_graph,
                                   /*allow_unused=*/true)[0];
  if (!g.defined()) g = torch::zeros_like(x);  // H does not depend on x
  return create_graph ? g : g.detach();
}

torch::nn::Conv2d conv3x3(std::int64_t in, std::int64_t out, std::int64_t stride = 1) {
  return torch::nn::Conv2d(torch::nn::Conv2dOptions(in, out, 3).stride(stride).padding(1));
}

Tensor upsample_to(const Tensor& x, std::int64_t size) {
  return F::interpolate(x, F::InterpolateFuncOptions().size(std::vector<std::int64_t>{size, size}).mode(torch::kNearest));
}

}  // namespace

std::pair<Tensor, Tensor> hamiltonian_vector_field(const HamiltonianFn& H, const Tensor& q, const Tensor& p) {
  return {partial_derivative(H, q, p, /*wrt_q=*/false), -partial_derivative(H, q, p, /*wrt_q=*/true)};
}

std::pair<Tensor, Tensor> leapfrog_step(const HamiltonianFn& H, const Tensor& q, const Tensor& p, double h) {
  const Tensor p_half = p - (0.5 * h) * partial_derivative(H, q, p, true);
  const Tensor q_next = q + h * partial_derivative(H, q, p_half, false);
  const Tensor p_next = p_half - (0.5 * h) * partial_derivative(H, q_next, p_half, true);
  return {q_next, p_next};
}

// ---------------------------------------------------------------- networks

HgnModel::HgnModel(double dt, std::int64_t substeps) : dt_(dt), substeps_(substeps) {
  TORCH_CHECK(dt > 0.0, "hgn: dt must be > 0");
  TORCH_CHECK(substeps >= 1, "hgn: substeps must be >= 1");
  constexpr std::int64_t C = kHgnLatentChannels;
  // ELU convolutions 28 -> 14 -> 7 -> 4 (ELU as in the other models'
  // networks: no units die, where ReLU decoders collapsed to a constant
  // image on the tiny test sets); the last layer is linear and gives mean
  // and log-variance of the 2C channels of s0 (the published "transformer"
  // from the sample to (q, p) is folded into it).
  encoder_ = register_module(
      "encoder", torch::nn::Sequential(conv3x3(6, 32), torch::nn::ELU(), conv3x3(32, 64, 2), torch::nn::ELU(),
                                       conv3x3(64, 64), torch::nn::ELU(), conv3x3(64, 64, 2), torch::nn::ELU(),
                                       conv3x3(64, 64, 2), torch::nn::ELU(), conv3x3(64, 4 * C)));
  // Softplus, not ReLU: the dynamics are the gradient of H and training
  // differentiates them again, so H must have non-zero second derivatives.
  // No bias in the last layer: a constant in H moves nothing.
  hamiltonian_ = register_module(
      "hamiltonian",
      torch::nn::Sequential(
          conv3x3(2 * C, 64), torch::nn::Softplus(), conv3x3(64, 64), torch::nn::Softplus(), conv3x3(64, 64),
          torch::nn::Softplus(), torch::nn::Flatten(),
          torch::nn::Linear(torch::nn::LinearOptions(64 * kHgnLatentSize * kHgnLatentSize, 1).bias(false))));
  decoder_in_ = register_module("decoder_in", conv3x3(C, 64));
  decoder7_ = register_module("decoder7", conv3x3(64, 64));
  decoder14_ = register_module("decoder14", conv3x3(64, 32));
  decoder28_ = register_module("decoder28", conv3x3(32, 16));
  decoder_out_ = register_module("decoder_out", conv3x3(16, 3));
}

std::pair<Tensor, Tensor> HgnModel::encode(const Tensor& frame0, const Tensor& frame1) {
  TORCH_CHECK(frame0.dim() == 4 && frame0.sizes() == frame1.sizes() && frame0.size(1) == 3 && frame0.size(2) == 28 &&
                  frame0.size(3) == 28,
              "hgn encoder: expected two (N, 3, 28, 28) frames, got ", frame0.sizes(), " and ", frame1.sizes());
  const Tensor out = encoder_->forward(torch::cat({frame0, frame1}, 1));  // (N, 4C, 4, 4)
  return {out.narrow(1, 0, 2 * kHgnLatentChannels), out.narrow(1, 2 * kHgnLatentChannels, 2 * kHgnLatentChannels)};
}

Tensor HgnModel::hamiltonian(const Tensor& q, const Tensor& p) {
  // Divided by dt: the step is the dataset's dt (0.001 s for prism), and the
  // network's output then moves the latent by O(1) per frame from the start
  // instead of having to grow to O(1/dt) first.
  return hamiltonian_->forward(torch::cat({q, p}, 1)).squeeze(1) / dt_;
}

Tensor HgnModel::decode(const Tensor& q) {
  TORCH_CHECK(q.dim() == 4 && q.size(1) == kHgnLatentChannels && q.size(2) == kHgnLatentSize &&
                  q.size(3) == kHgnLatentSize,
              "hgn decoder: expected q of shape (N, ", kHgnLatentChannels, ", 4, 4), got ", q.sizes());
  Tensor x = F::elu(decoder_in_(q));                  // 64 x 4 x 4
  x = F::elu(decoder7_(upsample_to(x, 7)));           // 64 x 7 x 7
  x = F::elu(decoder14_(upsample_to(x, 14)));         // 32 x 14 x 14
  x = F::elu(decoder28_(upsample_to(x, 28)));         // 16 x 28 x 28
  // Linear, as the other decoders (the evaluation clamps to [0,1]): a
  // sigmoid output saturated at black on dark frames and stopped learning.
  return decoder_out_(x);                             // 3 x 28 x 28
}

std::pair<Tensor, Tensor> HgnModel::step(const Tensor& q, const Tensor& p) {
  const HamiltonianFn H = [this](const Tensor& qq, const Tensor& pp) { return hamiltonian(qq, pp); };
  const double h = dt_ / static_cast<double>(substeps_);
  std::pair<Tensor, Tensor> state{q, p};
  for (std::int64_t k = 0; k < substeps_; ++k) state = leapfrog_step(H, state.first, state.second, h);
  return state;
}

Tensor HgnModel::decode_rollout(const Tensor& s0, std::int64_t n_steps) {
  Tensor q = s0.narrow(1, 0, kHgnLatentChannels), p = s0.narrow(1, kHgnLatentChannels, kHgnLatentChannels);
  std::vector<Tensor> qs{q};
  for (std::int64_t t = 0; t < n_steps; ++t) {
    std::tie(q, p) = step(q, p);
    qs.push_back(q);
  }
  const std::int64_t B = s0.size(0);
  return decode(torch::stack(qs, 1).flatten(0, 1)).view({B, n_steps + 1, 3, 28, 28});  // one decoder batch
}

LossTerms HgnModel::forward_window(const Tensor& windows) {
  TORCH_CHECK(windows.dim() == 5 && windows.size(1) >= 2 && windows.size(2) == 3,
              "hgn: expected windows (B, L>=2, 3, 28, 28), got ", windows.sizes());
  const std::int64_t L = windows.size(1);
  const auto [mean, logvar] = encode(windows.select(1, 0), windows.select(1, 1));
  Tensor s0 = mean;
  if (is_training()) {
    // Drawn on the CPU generator, whose state the checkpoints hold, so that
    // --resume continues the same noise on any device.
    const Tensor eps = torch::randn(mean.sizes(), torch::TensorOptions().dtype(mean.dtype())).to(mean.device());
    s0 = mean + torch::exp(0.5 * logvar) * eps;
  }
  const Tensor frames = decode_rollout(s0, L - 1);                     // t = 0 .. L-1
  const Tensor err = (frames - windows).pow(2).mean({2, 3, 4});        // (B, L)
  LossTerms t;
  t.recon = err.mean();
  t.dyn = err.narrow(1, 1, L - 1).mean();
  t.kl = (0.5 * (mean.pow(2) + logvar.exp() - 1.0 - logvar)).flatten(1).sum(1).mean();
  t.total = t.recon + kHgnKlWeight * t.kl;
  t.ae = torch::zeros({}, windows.options());
  t.latent_r = torch::zeros({}, windows.options());
  t.latent_pi = torch::zeros({}, windows.options());
  t.spread = torch::zeros({}, windows.options());
  t.rotate = torch::zeros({}, windows.options());
  t.consensus = torch::zeros({}, windows.options());
  t.conservation = torch::zeros({}, windows.options());
  t.chart = torch::zeros({}, windows.options());
  t.fit = torch::zeros({}, windows.options());
  return t;
}

Tensor HgnModel::rollout_frames(const Tensor& frame0, const Tensor& frame1, std::int64_t n_steps) {
  TORCH_CHECK(n_steps >= 0, "hgn: n_steps must be >= 0");
  return decode_rollout(encode(frame0, frame1).first, n_steps);
}

Tensor HgnModel::predict_frames(const Tensor& frame0, const Tensor& frame1, std::int64_t n_steps) {
  TORCH_CHECK(n_steps >= 1, "hgn: n_steps must be >= 1");
  return rollout_frames(frame0, frame1, n_steps).narrow(1, 1, n_steps);
}

}  // namespace rbd::trainer
