#include "models.h"

#include <torch/nn/functional.h>
#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>
#include <vector>

#include "so3_torch.h"

namespace rbd::trainer {
namespace F = torch::nn::functional;
using torch::Tensor;

ModelKind parse_model_kind(const std::string& name) {
  if (name == "so3") return ModelKind::kSo3;
  if (name == "lstm") return ModelKind::kLstm;
  if (name == "node") return ModelKind::kNode;
  if (name == "hgn") return ModelKind::kHgn;
  throw std::runtime_error("unknown model '" + name + "' (expected so3, lstm, node or hgn)");
}

std::string model_kind_name(ModelKind kind) {
  switch (kind) {
    case ModelKind::kSo3: return "so3";
    case ModelKind::kLstm: return "lstm";
    case ModelKind::kNode: return "node";
    case ModelKind::kHgn: return "hgn";
  }
  return "?";
}

// ---------------------------------------------------------------- encoder

EncoderImpl::EncoderImpl(std::int64_t width) {
  using torch::nn::Conv2dOptions;
  TORCH_CHECK(width >= 1 && width <= 4, "encoder: width must be 1..4, got ", width);
  const std::int64_t c1 = 16 * width, c2 = 32 * width, hidden = 120 * width;
  conv1_ = register_module("conv1", torch::nn::Conv2d(Conv2dOptions(3, c1, 3)));
  conv2_ = register_module("conv2", torch::nn::Conv2d(Conv2dOptions(c1, c1, 3)));
  bn1_ = register_module("bn1", torch::nn::BatchNorm2d(c1));
  conv3_ = register_module("conv3", torch::nn::Conv2d(Conv2dOptions(c1, c2, 3)));
  conv4_ = register_module("conv4", torch::nn::Conv2d(Conv2dOptions(c2, c2, 3)));
  bn2_ = register_module("bn2", torch::nn::BatchNorm2d(c2));
  dense1_ = register_module("dense1", torch::nn::Linear(c2 * 16, hidden));
  bn3_ = register_module("bn3", torch::nn::BatchNorm1d(hidden));
  dense2_ = register_module("dense2", torch::nn::Linear(hidden, 84));
  dense3_ = register_module("dense3", torch::nn::Linear(84, 6));
}

Tensor EncoderImpl::forward(const Tensor& images) {
  TORCH_CHECK(images.dim() == 4 && images.size(1) == 3 && images.size(2) == 28 && images.size(3) == 28,
              "encoder: expected (N, 3, 28, 28) images, got ", images.sizes());
  // Channels-last (NHWC) storage lets oneDNN run the convolutions and their
  // backward passes without reorders (docs/performance.md); the memory
  // format changes strides only, never values or shapes.
  // Shapes for width 1; the channels scale with the width.
  Tensor x = F::elu(conv1_(images.contiguous(torch::MemoryFormat::ChannelsLast)));  // 16 x 26 x 26
  x = F::max_pool2d(F::elu(conv2_(x)), F::MaxPool2dFuncOptions(2));  // 16 x 12 x 12
  x = bn1_(x);
  x = F::elu(conv3_(x));                              // 32 x 10 x 10
  x = F::max_pool2d(F::elu(conv4_(x)), F::MaxPool2dFuncOptions(2));  // 32 x 4 x 4
  x = bn2_(x).flatten(1);                             // 512
  x = bn3_(F::elu(dense1_(x)));                       // 120
  x = F::elu(dense2_(x));                             // 84
  return dense3_(x);                                  // 6
}

// ---------------------------------------------------------------- decoder

DecoderImpl::DecoderImpl() {
  using torch::nn::Conv2dOptions;
  dense1_ = register_module("dense1", torch::nn::Linear(6, 84));
  dense2_ = register_module("dense2", torch::nn::Linear(84, 120));
  dense3_ = register_module("dense3", torch::nn::Linear(120, 512));
  conv1_ = register_module("conv1", torch::nn::Conv2d(Conv2dOptions(32, 32, 3).padding(1)));
  bn1_ = register_module("bn1", torch::nn::BatchNorm2d(32));
  conv2_ = register_module("conv2", torch::nn::Conv2d(Conv2dOptions(32, 16, 3).padding(1)));
  bn2_ = register_module("bn2", torch::nn::BatchNorm2d(16));
  conv3_ = register_module("conv3", torch::nn::Conv2d(Conv2dOptions(16, 16, 3)));
  conv4_ = register_module("conv4", torch::nn::Conv2d(Conv2dOptions(16, 3, 3)));
}

Tensor DecoderImpl::forward(const Tensor& latent) {
  TORCH_CHECK(latent.dim() == 2 && latent.size(1) == 6, "decoder: expected (N, 6), got ", latent.sizes());
  const auto up2 = F::InterpolateFuncOptions().scale_factor(std::vector<double>{2.0, 2.0}).mode(torch::kNearest);
  Tensor x = F::elu(dense1_(latent));
  x = F::elu(dense2_(x));
  x = F::elu(dense3_(x)).view({-1, 32, 4, 4}).contiguous(torch::MemoryFormat::ChannelsLast);  // as the encoder
  x = bn1_(F::elu(conv1_(F::interpolate(x, up2))));  // 32 x 8 x 8
  x = bn2_(F::elu(conv2_(F::interpolate(x, up2))));  // 16 x 16 x 16
  x = F::elu(conv3_(F::interpolate(x, up2)));        // 16 x 30 x 30
  return conv4_(x).contiguous();                     // 3 x 28 x 28, linear, NCHW
}

// ---------------------------------------------------------------- inertia

InertiaImpl::InertiaImpl() {
  // A random positive-definite start (seeded by torch::manual_seed): diagonal
  // of L in [0.5, 1.5], off-diagonal entries N(0, 0.1^2).
  const Tensor diag = 0.5 + torch::rand({3});
  diag_raw_ = register_parameter("diag_raw", torch::log(torch::expm1(diag)));  // softplus^-1
  lower_ = register_parameter("lower", 0.1 * torch::randn({3}));
}

Tensor InertiaImpl::J() {
  const Tensor d = F::softplus(diag_raw_) + 1e-3;
  const Tensor zero = torch::zeros({}, d.options());
  const Tensor L = torch::stack({torch::stack({d[0], zero, zero}), torch::stack({lower_[0], d[1], zero}),
                                 torch::stack({lower_[1], lower_[2], d[2]})});
  const Tensor M = torch::matmul(L, L.transpose(0, 1));
  return M / M.trace();
}

void InertiaImpl::set(const torch::Tensor& J_new) {
  torch::NoGradGuard no_grad;
  const Tensor L = torch::linalg::cholesky((J_new / J_new.trace()).to(diag_raw_.dtype()));
  // J() = M / tr M with M = L L^T and diag(L) = softplus(diag_raw) + 1e-3.
  diag_raw_.copy_(torch::log(torch::expm1(torch::diagonal(L) - 1e-3)));
  lower_.copy_(torch::stack({L[1][0], L[2][0], L[2][1]}));
}

void InertiaImpl::fix(const torch::Tensor& J_fixed) {
  set(J_fixed);
  diag_raw_.set_requires_grad(false);
  lower_.set_requires_grad(false);
}

// ---------------------------------------------------------------- models

void SequenceModel::fix_inertia(const torch::Tensor&) {
  throw std::runtime_error(model_kind_name(kind_) + " has no learned J to fix (so3 only)");
}

void SequenceModel::set_inertia(const torch::Tensor&) {
  throw std::runtime_error(model_kind_name(kind_) + " has no learned J to set (so3 only)");
}

SequenceModel::SequenceModel(ModelKind kind, double dt, std::int64_t substeps, std::int64_t encoder_width)
    : kind_(kind), dt_(dt), substeps_(substeps) {
  TORCH_CHECK(dt > 0.0, "model: dt must be > 0");
  TORCH_CHECK(substeps >= 1, "model: substeps must be >= 1");
  encoder_ = register_module("encoder", Encoder(encoder_width));
  decoder_ = register_module("decoder", Decoder());
}

Tensor SequenceModel::encode(const Tensor& images) { return s2s2_to_rotation(encoder_(images)); }

Tensor SequenceModel::decode(const Tensor& inertial_R_body) { return decoder_(rotation_to_s2s2(inertial_R_body)); }

LatentRollout SequenceModel::predict(const Tensor& R0, const Tensor& R1, std::int64_t n_steps, std::int64_t stride) {
  TORCH_CHECK(stride >= 1, "predict: stride must be >= 1, got ", stride);
  return predict_frames(R0, R1, n_steps, stride);
}

namespace {

void check_observed(const Tensor& R_obs, std::int64_t n_steps) {
  TORCH_CHECK(R_obs.dim() == 4 && R_obs.size(1) >= 3 && R_obs.size(2) == 3 && R_obs.size(3) == 3,
              "predict_observed: expected (B, N >= 3, 3, 3), got ", R_obs.sizes());
  TORCH_CHECK(n_steps >= 1, "predict_observed: n_steps must be >= 1");
}

class So3Model : public SequenceModel {
 public:
  So3Model(double dt, std::int64_t substeps, std::int64_t encoder_width)
      : SequenceModel(ModelKind::kSo3, dt, substeps, encoder_width) {
    inertia_ = register_module("inertia", Inertia());
  }

  Tensor inertia() override { return inertia_->J(); }
  void fix_inertia(const Tensor& J) override { inertia_->fix(J); }
  void set_inertia(const Tensor& J) override { inertia_->set(J); }
  Tensor predict_observed(const Tensor& R_obs, std::int64_t n_steps) override {
    return predict_after_fit(*this, R_obs, n_steps);
  }

 private:
  // The step dt_ s in s substeps_ RK4 steps: the same step length as s = 1.
  LatentRollout predict_frames(const Tensor& R0, const Tensor& R1, std::int64_t n_steps, std::int64_t stride) override {
    const double frame_dt = dt_ * static_cast<double>(stride);
    const Tensor J = inertia_->J();
    const Tensor J_inv = torch::inverse(J);
    const Tensor omega0_body = body_angular_velocity(R0, R1, frame_dt);
    const RigidBodyTensors initial{shepperd_quaternion(R0), momentum_from_angular_velocity(omega0_body, J)};
    const RigidBodyTensors states = rollout(initial, J_inv, frame_dt, substeps_ * stride, n_steps);
    return {quat_to_matrix(states.inertial_q_body), states.pi_body};
  }

  Inertia inertia_{nullptr};
};

// Reads the latents z_0, z_1 (given), then its own predictions; after reading
// z_t it predicts z_{t+1} = z_t + W h_t, re-projected to S^2 x S^2. The state
// starts at zero (deterministic evaluation).
class LstmModel : public SequenceModel {
 public:
  LstmModel(double dt, std::int64_t substeps, std::int64_t encoder_width)
      : SequenceModel(ModelKind::kLstm, dt, substeps, encoder_width) {
    lstm_ = register_module("lstm", torch::nn::LSTM(torch::nn::LSTMOptions(6, 50).num_layers(3)));
    head_ = register_module("head", torch::nn::Linear(50, 6));
  }

  LatentRollout predict_frames(const Tensor& R0, const Tensor& R1, std::int64_t n_steps, std::int64_t stride) override {
    TORCH_CHECK(stride == 1, "lstm: no time step to stretch, frame stride must be 1 (got ", stride, ")");
    const std::int64_t batch = R0.size(0);
    const Tensor zeros = torch::zeros({3, batch, 50}, R0.options());
    std::tuple<Tensor, Tensor> state{zeros, zeros};
    Tensor z = rotation_to_s2s2(R0);
    std::vector<Tensor> out;
    for (std::int64_t t = 0; t < n_steps; ++t) {
      auto result = lstm_->forward(z.unsqueeze(0), state);
      state = std::get<1>(result);
      const Tensor R_next = s2s2_to_rotation(z + head_(std::get<0>(result).squeeze(0)));
      out.push_back(R_next);
      // Frame 1 is given: read it instead of the prediction; afterwards the
      // model reads its own output (no teacher forcing).
      z = (t == 0) ? rotation_to_s2s2(R1) : rotation_to_s2s2(R_next);
    }
    return {torch::stack(out, 1), {}};
  }

  // Reads z_0 .. z_N-1 in one pass (the predictions it makes meanwhile are
  // not used), then predicts z_N = z_N-1 + W h_N-1 and reads its own output.
  Tensor predict_observed(const Tensor& R_obs, std::int64_t n_steps) override {
    check_observed(R_obs, n_steps);
    const std::int64_t B = R_obs.size(0), N = R_obs.size(1);
    const Tensor zeros = torch::zeros({3, B, 50}, R_obs.options());
    const Tensor z_obs = rotation_to_s2s2(R_obs).transpose(0, 1);  // (N, B, 6)
    auto result = lstm_->forward(z_obs, std::tuple<Tensor, Tensor>{zeros, zeros});
    Tensor h = std::get<0>(result).select(0, N - 1);
    std::tuple<Tensor, Tensor> state = std::get<1>(result);
    Tensor z = z_obs.select(0, N - 1);
    std::vector<Tensor> out;
    for (std::int64_t t = 0; t < n_steps; ++t) {
      const Tensor R_next = s2s2_to_rotation(z + head_(h));
      out.push_back(R_next);
      if (t + 1 == n_steps) break;
      z = rotation_to_s2s2(R_next);
      result = lstm_->forward(z.unsqueeze(0), state);
      h = std::get<0>(result).squeeze(0);
      state = std::get<1>(result);
    }
    return torch::stack(out, 1);
  }

 private:
  torch::nn::LSTM lstm_{nullptr};
  torch::nn::Linear head_{nullptr};
};

// State y = (z, w) in R^12 with z_0 = (e1, e2) of frame 0 and w_0 = z_1 - z_0
// (the latent velocity per step from the two given frames); y' = f(y), f an
// ELU MLP 12-50-50-12, time in units of dt, RK4 with `substeps` steps per dt.
// Frames decode from z re-projected to S^2 x S^2.
class NodeModel : public SequenceModel {
 public:
  NodeModel(double dt, std::int64_t substeps, std::int64_t encoder_width)
      : SequenceModel(ModelKind::kNode, dt, substeps, encoder_width) {
    fc1_ = register_module("fc1", torch::nn::Linear(12, 50));
    fc2_ = register_module("fc2", torch::nn::Linear(50, 50));
    fc3_ = register_module("fc3", torch::nn::Linear(50, 12));
  }

  // With stride s: w_0 = (z_1 - z_0) / s and s substeps_ RK4 steps per output.
  LatentRollout predict_frames(const Tensor& R0, const Tensor& R1, std::int64_t n_steps, std::int64_t stride) override {
    const Tensor z0 = rotation_to_s2s2(R0);
    const Tensor y0 = torch::cat({z0, (rotation_to_s2s2(R1) - z0) / static_cast<double>(stride)}, -1);
    return {torch::stack(flow(y0, n_steps, stride), 1), {}};
  }

  // The state at frame 0 fitted to the N encodings, then frames N .. N+n-1.
  Tensor predict_observed(const Tensor& R_obs, std::int64_t n_steps) override {
    check_observed(R_obs, n_steps);
    const std::int64_t N = R_obs.size(1);
    const std::vector<Tensor> frames = flow(fit_initial_state(R_obs), N - 1 + n_steps, 1);  // frames 1 .. N-1+n
    return torch::stack(std::vector<Tensor>(frames.begin() + (N - 1), frames.end()), 1);
  }

 private:
  Tensor f(const Tensor& y) { return fc3_(F::elu(fc2_(F::elu(fc1_(y))))); }

  // The attitudes of frames 1 .. n_steps from the state y (B, 12) at frame
  // 0 under the vector field `field`: classical RK4, `steps` steps of 1 /
  // substeps_ per frame (time in units of dt).
  template <class Field>
  std::vector<Tensor> rk4_frames(const Field& field, Tensor y, std::int64_t n_steps, std::int64_t steps) const {
    const double h = 1.0 / static_cast<double>(substeps_);
    std::vector<Tensor> out;
    for (std::int64_t t = 0; t < n_steps; ++t) {
      for (std::int64_t k = 0; k < steps; ++k) {
        const Tensor k1 = field(y);
        const Tensor k2 = field(y + 0.5 * h * k1);
        const Tensor k3 = field(y + 0.5 * h * k2);
        const Tensor k4 = field(y + h * k3);
        y = y + (h / 6.0) * (((k1 + 2.0 * k2) + 2.0 * k3) + k4);
      }
      out.push_back(s2s2_to_rotation(y.narrow(-1, 0, 6)));
    }
    return out;
  }

  // Frames 1 .. n_steps under the network, frames `stride` dt apart.
  std::vector<Tensor> flow(const Tensor& y, std::int64_t n_steps, std::int64_t stride) {
    return rk4_frames([this](const Tensor& x) { return f(x); }, y, n_steps, substeps_ * stride);
  }

  // The residuals R(y)_i - R_obs,i of frames 0 .. N-1, (M, 9 N), for states
  // y (M, 12) in double, under the network's weights in double (no gradient).
  Tensor fit_residuals(const Tensor& y0, const Tensor& R_obs, const std::vector<Tensor>& w) const {
    const auto f64 = [&w](const Tensor& y) {
      return F::linear(F::elu(F::linear(F::elu(F::linear(y, w[0], w[1])), w[2], w[3])), w[4], w[5]);
    };
    std::vector<Tensor> frames = rk4_frames(f64, y0, R_obs.size(1) - 1, substeps_);
    frames.insert(frames.begin(), s2s2_to_rotation(y0.narrow(-1, 0, 6)));
    return (torch::stack(frames, 1) - R_obs).flatten(1);
  }

  // The initial state (B, 12), detached, fitted by least squares to frames
  // 0 .. N-1 as the so3 model's state is (fit_state): kNodeFitIterations
  // Levenberg-Marquardt steps in double with a forward-difference Jacobian,
  // from frame 0's latent and the chord's latent velocity to frame
  // m = max(1, (N-1)/4); a step is kept only where it lowers the cost.
  Tensor fit_initial_state(const Tensor& R_obs_in) {
    torch::NoGradGuard no_grad;
    const auto f64 = torch::kFloat64;
    const Tensor R_obs = R_obs_in.detach().to(f64);
    const std::vector<Tensor> w{fc1_->weight.to(f64), fc1_->bias.to(f64), fc2_->weight.to(f64),
                                fc2_->bias.to(f64), fc3_->weight.to(f64), fc3_->bias.to(f64)};
    const std::int64_t B = R_obs.size(0), N = R_obs.size(1), m = std::max<std::int64_t>(1, (N - 1) / 4);
    const Tensor z = rotation_to_s2s2(R_obs);
    Tensor y = torch::cat({z.select(1, 0), (z.select(1, m) - z.select(1, 0)) / static_cast<double>(m)}, -1);
    Tensor r = fit_residuals(y, R_obs, w);
    Tensor cost = r.pow(2).sum(1);
    Tensor lambda = torch::full({B}, 1e-3, y.options());
    const double eps = 1e-6;
    const Tensor eye = torch::eye(12, y.options());
    const Tensor R_rep = R_obs.unsqueeze(0).expand({12, B, N, 3, 3}).reshape({12 * B, N, 3, 3});
    for (int it = 0; it < kNodeFitIterations; ++it) {
      const Tensor shifted = (y.unsqueeze(0) + eps * eye.unsqueeze(1)).reshape({12 * B, 12});
      const Tensor r_shifted = fit_residuals(shifted, R_rep, w).view({12, B, -1});
      const Tensor jac = ((r_shifted - r.unsqueeze(0)) / eps).permute({1, 2, 0});  // (B, 9N, 12)
      const Tensor A = torch::matmul(jac.transpose(1, 2), jac);
      const Tensor g = torch::matmul(jac.transpose(1, 2), r.unsqueeze(2));
      const Tensor damped = A + (lambda.view({B, 1, 1}) * torch::diag_embed(torch::diagonal(A, 0, 1, 2)) + 1e-12 * eye);
      const Tensor y_new = y - torch::linalg::solve(damped, g, true).squeeze(2);
      const Tensor r_new = fit_residuals(y_new, R_obs, w);
      const Tensor cost_new = r_new.pow(2).sum(1);
      const Tensor better = torch::isfinite(cost_new) & (cost_new < cost);
      y = torch::where(better.unsqueeze(1), y_new, y);
      r = torch::where(better.unsqueeze(1), r_new, r);
      cost = torch::where(better, cost_new, cost);
      lambda = torch::where(better, lambda * 0.3, lambda * 10.0);
    }
    return y.to(R_obs_in.dtype());
  }

  torch::nn::Linear fc1_{nullptr}, fc2_{nullptr}, fc3_{nullptr};
};

}  // namespace

std::shared_ptr<SequenceModel> make_model(ModelKind kind, double dt, std::int64_t substeps,
                                          std::int64_t encoder_width) {
  switch (kind) {
    case ModelKind::kSo3: return std::make_shared<So3Model>(dt, substeps, encoder_width);
    case ModelKind::kLstm: return std::make_shared<LstmModel>(dt, substeps, encoder_width);
    case ModelKind::kNode: return std::make_shared<NodeModel>(dt, substeps, encoder_width);
    case ModelKind::kHgn: throw std::runtime_error("make_model: hgn has no SO(3) latent; it is an HgnModel (hgn.h)");
  }
  throw std::runtime_error("make_model: bad kind");
}

// ---------------------------------------------------------------- losses

namespace {

// Evaluates `fn` with gradient only when the term is used.
template <typename Fn>
Tensor term(double weight, Fn fn) {
  if (weight != 0.0) {
    return fn();
  }
  torch::NoGradGuard no_grad;
  return fn();
}

}  // namespace

Tensor rotation_about_z(const Tensor& phi) {
  const Tensor c = torch::cos(phi), s = torch::sin(phi), z = torch::zeros_like(phi), o = torch::ones_like(phi);
  return torch::stack({c, -s, z, s, c, z, z, z, o}, -1).view({-1, 3, 3});
}

Tensor rotate_images_about_camera_axis(const Tensor& images, const Tensor& phi) {
  const Tensor c = torch::cos(phi), s = torch::sin(phi), z = torch::zeros_like(phi);
  const Tensor affine = torch::stack({c, -s, z, s, c, z}, -1).view({-1, 2, 3}).to(images.dtype());
  const Tensor grid = F::affine_grid(affine, images.sizes(), /*align_corners=*/false);
  return F::grid_sample(images, grid,
                        F::GridSampleFuncOptions().mode(torch::kBilinear).padding_mode(torch::kZeros).align_corners(false));
}

Tensor consensus_loss(SequenceModel& model, const Tensor& R_ae, std::int64_t stride) {
  const std::int64_t B = R_ae.size(0), L = R_ae.size(1);
  const Tensor first = R_ae.narrow(1, 0, L - 1).flatten(0, 1);   // frame k of pair k
  const Tensor second = R_ae.narrow(1, 1, L - 1).flatten(0, 1);  // frame k+1
  // forward[b][k][s-1] ~ frame k+s, backward[b][k][s-1] ~ frame k+1-s.
  const Tensor forward = model.predict(first, second, L - 1, stride).inertial_R_body.view({B, L - 1, L - 1, 3, 3});
  const Tensor backward = model.predict(second, first, L - 1, stride).inertial_R_body.view({B, L - 1, L - 1, 3, 3});
  std::vector<Tensor> hypotheses;
  for (std::int64_t k = 0; k + 1 < L; ++k) {
    const Tensor before = backward.select(1, k).narrow(1, 0, k + 1).flip({1});  // frames 0 .. k
    const Tensor after = forward.select(1, k).narrow(1, 0, L - 1 - k);          // frames k+1 .. L-1
    hypotheses.push_back(torch::cat({before, after}, 1));
  }
  const Tensor err = (torch::stack(hypotheses, 1) - R_ae.unsqueeze(1)).pow(2).sum({-2, -1});  // (B, L-1, L)
  const Tensor best = std::get<0>(err.detach().median(-1)).argmin(1);                          // (B)
  return err.gather(1, best.view({B, 1, 1}).expand({B, 1, L})).mean();
}

Tensor conservation_loss(SequenceModel& model, const Tensor& R_ae, std::int64_t stride) {
  const std::int64_t L = R_ae.size(1);
  const Tensor J = model.inertia();
  const Tensor R_t = R_ae.narrow(1, 0, L - 1), R_t1 = R_ae.narrow(1, 1, L - 1);
  const Tensor omega_body = body_angular_velocity(R_t, R_t1, model.dt() * static_cast<double>(stride));  // (B, L-1, 3)
  const Tensor pi_body = momentum_from_angular_velocity(omega_body, J);
  const Tensor h_inertial = torch::matmul(0.5 * (R_t + R_t1), pi_body.unsqueeze(-1)).squeeze(-1);
  const Tensor energy = (omega_body * pi_body).sum(-1);                          // (B, L-1)
  constexpr double kTiny = 1e-12;  // a window at rest has no direction to hold
  const Tensor h_var = (h_inertial - h_inertial.mean(1, true)).pow(2).sum(-1).mean(1);
  const Tensor e_var = (energy - energy.mean(1, true)).pow(2).mean(1);
  return (h_var / (h_inertial.pow(2).sum(-1).mean(1) + kTiny) + e_var / (energy.pow(2).mean(1) + kTiny)).mean();
}

namespace {

// The fit's initial attitude: q_first turned by theta's delta.
Tensor fit_initial_attitude(const Tensor& theta, const Tensor& q_first) {
  const Tensor delta = theta.narrow(-1, 0, 3);
  const Tensor q_delta = torch::cat({torch::ones_like(delta.narrow(-1, 0, 1)), 0.5 * delta}, -1);
  return quat_mul(q_first, q_delta / q_delta.norm(2, -1, true));
}

// The fit's trajectories: theta (N, 6) = (delta, w) gives frames 0 .. L-1 of
// the torque-free motion that starts at R_first turned by the small body
// rotation delta (quaternion (1, delta/2), normalised) with the body angular
// velocity w / frame_dt (w: the rotation per frame), under J.
Tensor fit_trajectory(const Tensor& theta, const Tensor& q_first, const Tensor& J, const Tensor& J_inv,
                      double frame_dt, std::int64_t substeps, std::int64_t L) {
  const Tensor q0 = fit_initial_attitude(theta, q_first);
  const Tensor pi0 = momentum_from_angular_velocity(theta.narrow(-1, 3, 3) / frame_dt, J);
  const RigidBodyTensors states = rollout({q0, pi0}, J_inv, frame_dt, substeps, L - 1);
  return torch::cat({quat_to_matrix(q0).unsqueeze(1), quat_to_matrix(states.inertial_q_body)}, 1);
}

// What fit_loss needs to know of a window's trajectories.
struct FitProblem {
  Tensor J, J_inv;  // the model's, detached, in double
  double frame_dt = 0.0;
  std::int64_t substeps = 0, L = 0;
  double robust_scale = 0.0;  // c of fit_loss; 0: least squares
};

// Per frame e = ||R - R_fit||_F^2 from residuals (N, 9 L): (N, L).
Tensor fit_frame_errors(const Tensor& r, std::int64_t L) { return r.reshape({r.size(0), L, 9}).pow(2).sum(-1); }

// The window's cost: sum e, or with c > 0 the Cauchy cost sum c log(1 + e / c),
// which counts a frame far off the trajectory (an encoder that confused a
// face) about log e, not e.
Tensor fit_window_cost(const Tensor& r, const FitProblem& p) {
  const Tensor e = fit_frame_errors(r, p.L);
  return p.robust_scale > 0.0 ? (p.robust_scale * torch::log1p(e / p.robust_scale)).sum(-1) : e.sum(-1);
}

// kFitIterations Levenberg-Marquardt steps from theta (N, 6) for the targets
// (N, 9 L) and the trajectories' first attitudes q_first (N, 4), all double,
// no gradient; a step is kept only where it lowers the cost. With c > 0 each
// frame's residuals carry the weight sqrt(1 / (1 + e / c)) (iteratively
// reweighted least squares for the Cauchy cost). Returns (theta, cost (N)).
std::pair<Tensor, Tensor> fit_levenberg_marquardt(Tensor theta, const Tensor& target, const Tensor& q_first,
                                                  const FitProblem& p) {
  const std::int64_t N = target.size(0), L = p.L;
  constexpr double kEps = 1e-6;  // finite-difference step of theta
  const Tensor probes = torch::cat({torch::zeros({1, 6}, target.options()), kEps * torch::eye(6, target.options())});
  const Tensor q_probed = q_first.repeat_interleave(7, 0);
  // Residuals at theta and at its 6 probes: r (N, 9 L), Jacobian^T (N, 6, 9 L).
  auto linearise = [&](const Tensor& th) {
    const Tensor at = (th.unsqueeze(1) + probes).flatten(0, 1);  // (7 N, 6)
    const Tensor R = fit_trajectory(at, q_probed, p.J, p.J_inv, p.frame_dt, p.substeps, L);
    const Tensor r = (R.flatten(1).view({N, 7, -1}) - target.unsqueeze(1));
    return std::make_pair(r.select(1, 0), (r.narrow(1, 1, 6) - r.narrow(1, 0, 1)) / kEps);
  };
  auto [r, jac_t] = linearise(theta);
  Tensor cost = fit_window_cost(r, p), damping = torch::full({N}, 1e-3, target.options());
  const double c = p.robust_scale;
  for (int i = 0; i < kFitIterations; ++i) {
    const Tensor sqrt_w = c > 0.0 ? torch::rsqrt(1.0 + fit_frame_errors(r, L) / c).unsqueeze(-1).expand({N, L, 9}).reshape({N, 9 * L})
                                  : torch::ones_like(r);
    const Tensor jac_w = jac_t * sqrt_w.unsqueeze(1), r_w = r * sqrt_w;
    const Tensor H = torch::matmul(jac_w, jac_w.transpose(-1, -2));  // (N, 6, 6)
    const Tensor H_damped = H + damping.view({N, 1, 1}) * torch::diag_embed(torch::diagonal(H, 0, -2, -1) + 1e-9);
    const Tensor step = torch::linalg::solve(H_damped, -torch::matmul(jac_w, r_w.unsqueeze(-1)), /*left=*/true).squeeze(-1);
    const Tensor candidate = theta + step;
    auto [r_new, jac_new] = linearise(candidate);
    const Tensor cost_new = fit_window_cost(r_new, p);
    const Tensor better = cost_new < cost;  // false where NaN
    theta = torch::where(better.unsqueeze(-1), candidate, theta);
    r = torch::where(better.unsqueeze(-1), r_new, r);
    jac_t = torch::where(better.view({N, 1, 1}), jac_new, jac_t);
    cost = torch::where(better, cost_new, cost);
    damping = torch::where(better, damping * 0.3, damping * 10.0);
  }
  return {theta, cost};
}

// The fit's starts for R (B, L, 3, 3), double: (q_first (B, n, 4), theta (B, n, 6)).
// Start 0 takes frame 0 and the rotation per frame of the chord from frame 0
// to frame m = max(1, (L-1)/4) (a chord m frames long averages the frames'
// error down by m). Start j >= 1 trusts frames a_j, a_j + 1 instead, with
// a_j = round(j (L-2) / (n-1)): their chord's momentum, carried back to frame
// 0 under J (torque-free motion reversed is torque-free motion with Pi -> -Pi),
// so that a window whose first frames are wrong still has a start near its
// trajectory.
std::pair<Tensor, Tensor> fit_starts(const Tensor& R, const FitProblem& p, std::int64_t n) {
  const std::int64_t B = R.size(0), L = p.L;
  const std::int64_t m = std::max<std::int64_t>(1, (L - 1) / 4);
  std::vector<Tensor> q_first{shepperd_quaternion(R.select(1, 0))};
  std::vector<Tensor> w_first{so3_log(torch::matmul(R.select(1, 0).transpose(-1, -2), R.select(1, m))) / static_cast<double>(m)};
  for (std::int64_t j = 1; j < n; ++j) {
    const std::int64_t a = std::max<std::int64_t>(
        1, static_cast<std::int64_t>(std::lround(static_cast<double>(j * (L - 2)) / static_cast<double>(n - 1))));
    const Tensor Ra = R.select(1, a);
    const Tensor w_a = so3_log(torch::matmul(Ra.transpose(-1, -2), R.select(1, a + 1)));
    const Tensor pi_a = momentum_from_angular_velocity(w_a / p.frame_dt, p.J);
    const RigidBodyTensors back = rollout({shepperd_quaternion(Ra), -pi_a}, p.J_inv, p.frame_dt, p.substeps, a);
    q_first.push_back(back.inertial_q_body.select(1, a - 1));
    w_first.push_back(-angular_velocity_from_momentum(back.pi_body.select(1, a - 1), p.J_inv) * p.frame_dt);
  }
  const Tensor w = torch::stack(w_first, 1);  // (B, n, 3)
  return {torch::stack(q_first, 1), torch::cat({torch::zeros({B, n, 3}, w.options()), w}, -1)};
}

// The best of `starts` fits per window of R (B, L, 3, 3), double, no
// gradient: (theta (B, 6), q_first (B, 4)) as fit_trajectory takes them.
std::pair<Tensor, Tensor> best_fit(const Tensor& R, const FitProblem& p, std::int64_t starts) {
  const std::int64_t B = R.size(0);
  const auto [q_starts, theta_starts] = fit_starts(R, p, starts);  // (B, n, 4), (B, n, 6)
  const Tensor target = R.flatten(1).repeat_interleave(starts, 0);  // (B n, 9 L)
  const auto [fitted, cost] = fit_levenberg_marquardt(theta_starts.flatten(0, 1), target, q_starts.flatten(0, 1), p);
  const Tensor best = cost.view({B, starts}).argmin(1).view({B, 1, 1});
  return {fitted.view({B, starts, 6}).gather(1, best.expand({B, 1, 6})).squeeze(1),
          q_starts.gather(1, best.expand({B, 1, 4})).squeeze(1)};
}

}  // namespace

Tensor fit_loss(SequenceModel& model, const Tensor& R_ae, std::int64_t stride, double robust_scale,
                std::int64_t starts, bool per_motion) {
  TORCH_CHECK(robust_scale >= 0.0, "fit_loss: robust_scale must be >= 0");
  TORCH_CHECK(starts >= 1, "fit_loss: starts must be >= 1");
  const std::int64_t L = R_ae.size(1);
  const Tensor J = model.inertia();
  const Tensor J_inv = torch::inverse(J);
  const double frame_dt = model.dt() * static_cast<double>(stride);
  const std::int64_t substeps = model.substeps() * stride;
  Tensor theta, q_first;  // (B, 6), (B, 4): the best start's fit, without gradient
  {
    torch::NoGradGuard no_grad;
    const auto f64 = torch::kFloat64;
    const FitProblem p{J.detach().to(f64), J_inv.detach().to(f64), frame_dt, substeps, L, robust_scale};
    const auto [fitted, q] = best_fit(R_ae.detach().to(f64), p, starts);
    theta = fitted.to(R_ae.dtype());
    q_first = q.to(R_ae.dtype());
  }
  // theta minimises the cost, so the gradient of the fitted cost is that of
  // this expression with theta held (the envelope theorem): it reaches the
  // frames and J, not the fit.
  const Tensor e = (R_ae - fit_trajectory(theta, q_first, J, J_inv, frame_dt, substeps, L)).pow(2).sum({-2, -1});
  const Tensor cost = robust_scale > 0.0 ? robust_scale * torch::log1p(e / robust_scale) : e;  // (B, L)
  if (!per_motion) return cost.mean();
  // Per unit of the window's own motion: shrinking the latent's motion
  // shrinks the residuals too, and here it no longer pays.
  const Tensor motion = (R_ae.narrow(1, 1, L - 1) - R_ae.narrow(1, 0, L - 1)).pow(2).sum({-2, -1}).mean(-1);  // (B)
  constexpr double kTiny = 1e-6;  // a window at rest
  return (cost.mean(-1) / (motion + kTiny)).mean();
}

RigidBodyTensors fit_state(SequenceModel& model, const Tensor& R_obs, std::int64_t starts) {
  TORCH_CHECK(model.kind() == ModelKind::kSo3, "fit_state: the so3 model only");
  TORCH_CHECK(R_obs.dim() == 4 && R_obs.size(1) >= 3, "fit_state: expected (B, N >= 3, 3, 3), got ", R_obs.sizes());
  TORCH_CHECK(starts >= 1 && starts <= 16, "fit_state: starts must be in [1, 16]");
  torch::NoGradGuard no_grad;
  const auto f64 = torch::kFloat64;
  const Tensor J = model.inertia().detach().to(f64);
  const Tensor J_inv = torch::inverse(J);
  const FitProblem p{J, J_inv, model.dt(), model.substeps(), R_obs.size(1), 0.0};
  const auto [theta, q_first] = best_fit(R_obs.detach().to(f64), p, starts);
  const Tensor pi0 = momentum_from_angular_velocity(theta.narrow(-1, 3, 3) / model.dt(), J);
  return {fit_initial_attitude(theta, q_first).to(R_obs.dtype()), pi0.to(R_obs.dtype())};
}

Tensor predict_after_fit(SequenceModel& model, const Tensor& R_obs, std::int64_t n_steps, std::int64_t starts) {
  TORCH_CHECK(n_steps >= 1, "predict_after_fit: n_steps must be >= 1");
  torch::NoGradGuard no_grad;
  const RigidBodyTensors s0 = fit_state(model, R_obs, starts);
  const std::int64_t N = R_obs.size(1);
  const Tensor J_inv = torch::inverse(model.inertia().detach().to(s0.pi_body.dtype()));
  const RigidBodyTensors states = rollout(s0, J_inv, model.dt(), model.substeps(), N - 1 + n_steps);
  return quat_to_matrix(states.inertial_q_body.narrow(1, N - 1, n_steps));
}

LossTerms compute_losses(SequenceModel& model, const Tensor& all_frames, const LossWeights& weights, bool report_unused,
                         const Tensor& chart_R) {
  TORCH_CHECK(all_frames.dim() == 5, "compute_losses: expected (B, L, 3, H, W), got ", all_frames.sizes());
  const std::int64_t S = weights.frame_stride;
  TORCH_CHECK(S >= 1, "compute_losses: frame_stride must be >= 1, got ", S);
  const Tensor windows = S == 1 ? all_frames : all_frames.slice(1, 0, all_frames.size(1), S);
  TORCH_CHECK(windows.size(1) >= 3, "compute_losses: ", windows.size(1), " frames kept of ", all_frames.size(1),
              " at frame stride ", S, " (at least 3 needed)");
  const std::int64_t B = windows.size(0);
  const std::int64_t L = windows.size(1);
  const Tensor frames = windows.flatten(0, 1);                     // (B L, 3, H, W)
  const Tensor R_ae = model.encode(frames).view({B, L, 3, 3});     // encoded latents
  // The rollouts' chunks (B C, K, ...): C = 1, K = L unless rollout_frames cuts the window.
  const std::int64_t K = weights.rollout_frames >= 3 && weights.rollout_frames < L ? weights.rollout_frames : L;
  const std::int64_t C = L / K;
  const Tensor R_chunks = R_ae.narrow(1, 0, C * K).reshape({B * C, K, 3, 3});
  const Tensor window_chunks = windows.narrow(1, 0, C * K).reshape({B * C, K, windows.size(2), windows.size(3), windows.size(4)});
  const LatentRollout dyn = model.predict(R_chunks.select(1, 0), R_chunks.select(1, 1), K - 1, S);  // t = 1 .. K-1
  const Tensor targets_dyn = window_chunks.narrow(1, 1, K - 1);

  LossTerms t;
  const Tensor unused = torch::zeros({}, windows.options());
  t.ae = !report_unused && weights.ae == 0.0
             ? unused
             : term(weights.ae, [&] {
                 const Tensor R = weights.ae_decoder_only ? R_ae.detach() : R_ae;
                 return (model.decode(R.flatten(0, 1)) - frames).pow(2).mean();
               });
  t.dyn = !report_unused && weights.dyn == 0.0 ? unused : term(weights.dyn, [&] {
    return (model.decode(dyn.inertial_R_body.flatten(0, 1)) - targets_dyn.flatten(0, 1)).pow(2).mean();
  });
  if (model.kind() == ModelKind::kSo3) {
    t.latent_r = term(weights.latent_r, [&] {
      const Tensor rel = torch::matmul(R_chunks.narrow(1, 1, K - 1).transpose(-1, -2), dyn.inertial_R_body);
      return (torch::eye(3, rel.options()) - rel).pow(2).sum({-2, -1}).mean();
    });
    // Reported only when used, as rotate: it costs 2 (L-1) rollouts.
    t.consensus = weights.consensus != 0.0 ? consensus_loss(model, R_chunks, S) : unused;
    t.conservation = weights.conservation != 0.0 ? conservation_loss(model, R_ae, S) : unused;
    t.fit = weights.fit != 0.0 ? fit_loss(model, R_chunks, S, weights.fit_robust_scale, weights.fit_starts, weights.fit_per_motion) : unused;
    t.latent_pi = term(weights.latent_pi, [&] {
      const Tensor J = model.inertia();
      // Pi_ae_i for i = 1 .. L-2 from frames (i, i+1), compared with Pi_dyn_i.
      const double frame_dt = model.dt() * static_cast<double>(S);
      const Tensor omega_ae =
          body_angular_velocity(R_chunks.narrow(1, 1, K - 2), R_chunks.narrow(1, 2, K - 2), frame_dt);
      const Tensor pi_ae = momentum_from_angular_velocity(omega_ae, J);
      const Tensor pi_dyn = dyn.pi_body.narrow(1, 0, K - 2);
      return ((pi_ae - pi_dyn) * frame_dt).pow(2).sum(-1).mean();
    });
  } else {
    TORCH_CHECK(weights.latent_r == 0.0 && weights.latent_pi == 0.0 && weights.consensus == 0.0 &&
                    weights.conservation == 0.0 && weights.fit == 0.0,
                "the latent losses need the so3 model (baselines have no SO(3) dynamics state)");
    t.latent_r = torch::zeros({}, windows.options());
    t.consensus = torch::zeros({}, windows.options());
    t.conservation = torch::zeros({}, windows.options());
    t.fit = torch::zeros({}, windows.options());
    t.latent_pi = torch::zeros({}, windows.options());
  }
  t.spread = term(weights.spread, [&] { return R_ae.flatten(0, 1).mean(0).pow(2).sum(); });
  TORCH_CHECK(weights.chart == 0.0 || chart_R.defined(), "compute_losses: the chart term needs the chart's attitudes");
  if (chart_R.defined()) {
    TORCH_CHECK(chart_R.dim() == 4 && chart_R.size(0) == B && chart_R.size(1) == all_frames.size(1),
                "compute_losses: chart attitudes ", chart_R.sizes(), " for windows ", all_frames.sizes());
    const Tensor chart = S == 1 ? chart_R : chart_R.slice(1, 0, chart_R.size(1), S);
    t.chart = term(weights.chart, [&] { return (R_ae - chart).pow(2).sum({-2, -1}).mean(); });
  } else {
    t.chart = unused;
  }
  if (weights.rotate != 0.0) {
    const Tensor phi = (torch::rand({B * L}, windows.options()) * 2.0 - 1.0) * M_PI;
    const Tensor turned = model.encode(rotate_images_about_camera_axis(frames, phi));
    const Tensor expected = torch::matmul(rotation_about_z(phi), R_ae.flatten(0, 1));
    t.rotate = (turned - expected).pow(2).sum({-2, -1}).mean();
  } else {
    t.rotate = torch::zeros({}, windows.options());  // reported only when used: it costs an encoder pass
  }
  t.total = weights.ae * t.ae + weights.dyn * t.dyn + weights.latent_r * t.latent_r + weights.latent_pi * t.latent_pi +
            weights.spread * t.spread + weights.rotate * t.rotate + weights.consensus * t.consensus +
            weights.conservation * t.conservation + weights.fit * t.fit + weights.chart * t.chart;
  t.recon = torch::zeros({}, windows.options());
  t.kl = torch::zeros({}, windows.options());
  return t;
}

}  // namespace rbd::trainer
