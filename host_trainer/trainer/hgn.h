// The Hamiltonian Generative Network baseline (Toth et al. 2020, "Hamiltonian
// Generative Networks", ICLR 2020), adapted to 28x28 RGB frames and to the
// evaluation's two given frames (docs/training.md, "HGN"):
//   encoder      frames 0 and 1 stacked on channels (N, 6, 28, 28) -> mean and
//                log-variance of the initial state s0 = (q, p), each (16, 4, 4);
//   hamiltonian  H(q, p) -> scalar, a softplus convolutional network;
//   dynamics     dq/dt = dH/dp, dp/dt = -dH/dq by automatic differentiation,
//                integrated by leapfrog, `substeps` steps per frame interval dt;
//   decoder      q alone -> image (N, 3, 28, 28), linear (clamped to [0,1] by the evaluation).
// It has no rotation latent, so it is not a SequenceModel: it scores a
// training window itself (forward_window) and predicts frames, not rotations.
#pragma once

#include <torch/nn.h>
#include <torch/types.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <utility>

#include "models.h"

namespace rbd::trainer {

// Shape of q and of p: 16 channels of 4x4, the published latent.
constexpr std::int64_t kHgnLatentChannels = 16;
constexpr std::int64_t kHgnLatentSize = 4;
// Weight of the KL term on the mean-pixel-MSE reconstruction: a KL weight of
// 0.1 on a squared error summed over the 28*28*3 values of the 10 frames of a
// default window, divided by that count (docs/training.md).
constexpr double kHgnKlWeight = 0.1 / (10.0 * 28.0 * 28.0 * 3.0);

// A Hamiltonian: (q, p) of batch size N -> energies (N).
using HamiltonianFn = std::function<torch::Tensor(const torch::Tensor& q, const torch::Tensor& p)>;

// Hamilton's equations (dq/dt, dp/dt) = (dH/dp, -dH/dq) at (q, p). With
// gradient mode on, the derivatives are themselves differentiable
// (create_graph), so that a loss on the trajectory trains H; with it off
// they are computed all the same and returned detached.
std::pair<torch::Tensor, torch::Tensor> hamiltonian_vector_field(const HamiltonianFn& H, const torch::Tensor& q,
                                                                 const torch::Tensor& p);

// One leapfrog step of size h (the published HGN integrator):
//   p' = p - h/2 dH/dq(q, p),  q_next = q + h dH/dp(q, p'),  p_next = p' - h/2 dH/dq(q_next, p').
// For a separable H = T(p) + V(q) this is Stormer-Verlet (symplectic, second order).
std::pair<torch::Tensor, torch::Tensor> leapfrog_step(const HamiltonianFn& H, const torch::Tensor& q,
                                                      const torch::Tensor& p, double h);

class HgnModel : public torch::nn::Module {
 public:
  HgnModel(double dt, std::int64_t substeps);
  double dt() const { return dt_; }

  // Frames 0 and 1 (N, 3, 28, 28) each -> mean and log-variance of s0 = (q, p),
  // each (N, 2C, 4, 4) with q in channels 0 .. C-1 and p in C .. 2C-1.
  std::pair<torch::Tensor, torch::Tensor> encode(const torch::Tensor& frame0, const torch::Tensor& frame1);
  // H(q, p) (N) with q, p (N, C, 4, 4); the network's output divided by dt.
  torch::Tensor hamiltonian(const torch::Tensor& q, const torch::Tensor& p);
  // q (N, C, 4, 4) -> image (N, 3, 28, 28), unconstrained like the other decoders.
  torch::Tensor decode(const torch::Tensor& q);
  // The state one frame interval dt later: `substeps` leapfrog steps of dt / substeps.
  std::pair<torch::Tensor, torch::Tensor> step(const torch::Tensor& q, const torch::Tensor& p);

  // The losses of a batch of windows (B, L, 3, 28, 28) in [0,1], L >= 2,
  // with s0 a reparameterised sample of the posterior in training mode and
  // its mean in evaluation mode, q_i the state after i frame intervals:
  //   recon  mean pixel MSE of decode(q_i) against x_i, i = 0 .. L-1;
  //   dyn    the same over i = 1 .. L-1 only (reported; the frames the
  //          other models' L_dyn scores);
  //   kl     KL(N(mean, var) || N(0, I)) summed over the latent, mean over B;
  //   total  recon + kHgnKlWeight * kl.
  // ae, latent_r and latent_pi are zero.
  LossTerms forward_window(const torch::Tensor& windows);
  // From the posterior mean given frames 0 and 1 (B, 3, 28, 28): the
  // decoded frames 0 .. n_steps (B, n_steps + 1, 3, 28, 28).
  torch::Tensor rollout_frames(const torch::Tensor& frame0, const torch::Tensor& frame1, std::int64_t n_steps);
  // The predicted frames 1 .. n_steps (B, n_steps, 3, 28, 28), frame t after
  // t frame intervals: the frames the other models' predict() gives.
  torch::Tensor predict_frames(const torch::Tensor& frame0, const torch::Tensor& frame1, std::int64_t n_steps);

 private:
  // decode(q_i) for i = 0 .. n_steps from s0 (B, 2C, 4, 4): (B, n_steps + 1, 3, 28, 28).
  torch::Tensor decode_rollout(const torch::Tensor& s0, std::int64_t n_steps);

  double dt_;
  std::int64_t substeps_;
  torch::nn::Sequential encoder_{nullptr};
  torch::nn::Sequential hamiltonian_{nullptr};
  torch::nn::Conv2d decoder_in_{nullptr};
  torch::nn::Conv2d decoder7_{nullptr}, decoder14_{nullptr}, decoder28_{nullptr}, decoder_out_{nullptr};
};

}  // namespace rbd::trainer
