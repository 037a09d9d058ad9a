// The networks: the paper's image encoder to SO(3), a decoder from SO(3)
// back to images that sees nothing of the target frame, the learned
// moment-of-inertia tensor, and three latent dynamics models on the same
// encoder/decoder:
//   so3   the paper's model: Omega_0 from two encoded frames, Pi_0 = J Omega_0,
//         RK4 on (q, Pi) with the learned J (Lie-Poisson + quaternion kinematics);
//   lstm  3-layer LSTM (hidden 50) on the 6-d latent (e1, e2);
//   node  neural ODE: an ELU MLP on (latent, latent velocity), RK4 at dt.
// The fourth baseline, hgn, has a latent of its own and lives in hgn.h.
// Every model is given the first two frames of a sequence and predicts the
// latent rotations of frames 1 .. n autoregressively (docs/training.md).
#pragma once

#include <torch/nn.h>
#include <torch/types.h>

#include <cstdint>
#include <memory>
#include <string>

namespace rbd::trainer {

enum class ModelKind { kSo3, kLstm, kNode, kHgn };
ModelKind parse_model_kind(const std::string& name);  // "so3" | "lstm" | "node" | "hgn"; throws otherwise
std::string model_kind_name(ModelKind kind);

// 28x28 RGB in [0,1] (N, 3, 28, 28) -> z in R^6 (N, 6). REFERENCE-NOTES "Network".
class EncoderImpl : public torch::nn::Module {
 public:
  EncoderImpl();
  torch::Tensor forward(const torch::Tensor& images);

 private:
  torch::nn::Conv2d conv1_{nullptr}, conv2_{nullptr}, conv3_{nullptr}, conv4_{nullptr};
  torch::nn::BatchNorm2d bn1_{nullptr}, bn2_{nullptr};
  torch::nn::Linear dense1_{nullptr}, dense2_{nullptr}, dense3_{nullptr};
  torch::nn::BatchNorm1d bn3_{nullptr};
};
TORCH_MODULE(Encoder);

// (e1, e2) in S^2 x S^2 (N, 6) -> image (N, 3, 28, 28). Dense 6-84-120-512,
// reshape 32x4x4, then three nearest-neighbour 2x upsamplings with 3x3
// convolutions (4 -> 8 -> 16 -> 32, two unpadded convolutions 32 -> 30 -> 28).
// ELU after every layer but the last, BatchNorm after the first two
// convolution blocks (foldable into the following convolution at export).
// The output is linear (unconstrained); evaluation clamps it to [0,1].
class DecoderImpl : public torch::nn::Module {
 public:
  DecoderImpl();
  torch::Tensor forward(const torch::Tensor& latent);

 private:
  torch::nn::Linear dense1_{nullptr}, dense2_{nullptr}, dense3_{nullptr};
  torch::nn::Conv2d conv1_{nullptr}, conv2_{nullptr}, conv3_{nullptr}, conv4_{nullptr};
  torch::nn::BatchNorm2d bn1_{nullptr}, bn2_{nullptr};
};
TORCH_MODULE(Decoder);

// J = M / tr(M), M = L L^T, L lower-triangular with diagonal softplus(.) + 1e-3:
// symmetric positive definite by construction. Only the shape of J matters to
// the motion (Omega is invariant under J -> sJ), so the trace is fixed at 1;
// this also stops the Pi loss from shrinking J towards 0.
class InertiaImpl : public torch::nn::Module {
 public:
  InertiaImpl();
  torch::Tensor J();  // (3, 3)

 private:
  torch::Tensor diag_raw_;
  torch::Tensor lower_;
};
TORCH_MODULE(Inertia);

struct LatentRollout {
  torch::Tensor inertial_R_body;  // (B, n, 3, 3), t = 1 .. n
  torch::Tensor pi_body;          // (B, n, 3), so3 only (undefined otherwise)
};

class SequenceModel : public torch::nn::Module {
 public:
  SequenceModel(ModelKind kind, double dt, std::int64_t substeps);
  ModelKind kind() const { return kind_; }
  double dt() const { return dt_; }

  // (N, 3, H, W) in [0,1] -> inertial_R_body (N, 3, 3).
  torch::Tensor encode(const torch::Tensor& images);
  // (N, 3, 3) -> (N, 3, 28, 28).
  torch::Tensor decode(const torch::Tensor& inertial_R_body);
  // From the encoded frames 0 and 1 (B, 3, 3) each, the latent rotations of
  // frames 1 .. n_steps.
  virtual LatentRollout predict(const torch::Tensor& R0, const torch::Tensor& R1, std::int64_t n_steps) = 0;
  // The learned J (so3) or an undefined tensor.
  virtual torch::Tensor inertia() { return {}; }

 protected:
  ModelKind kind_;
  double dt_;
  std::int64_t substeps_;
  Encoder encoder_{nullptr};
  Decoder decoder_{nullptr};
};

// so3, lstm or node; hgn is not a SequenceModel (hgn.h) and is refused.
std::shared_ptr<SequenceModel> make_model(ModelKind kind, double dt, std::int64_t substeps);

struct LossWeights {
  double ae = 1.0;
  double dyn = 1.0;
  double latent_r = 1.0;
  double latent_pi = 1.0;
  double spread = 0.0;
  double rotate = 0.0;
};

struct LossTerms {
  torch::Tensor ae, dyn, latent_r, latent_pi, spread, rotate, total;  // scalars
  torch::Tensor recon, kl;                            // hgn's terms (hgn.h); zero for the others
};

// The paper's losses (section 3.5) on a batch of windows (B, L, 3, H, W) in
// [0,1], L >= 3 (see docs/training.md for the exact index ranges):
//   ae        mean pixel MSE of decode(encode(x_i)), i = 0 .. L-1;
//   dyn       mean pixel MSE of decode(R_dyn_i) vs x_i, i = 1 .. L-1;
//   latent_r  mean ||I - R_ae_i^T R_dyn_i||_F^2, i = 1 .. L-1;
//   latent_pi mean ||(Pi_ae_i - Pi_dyn_i) dt||^2, i = 1 .. L-2, with
//             Pi_ae_i = J log(R_ae_i^T R_ae_{i+1}) / dt (so3 only);
//   spread    ||mean of R_ae over the batch's frames||_F^2: 0 for attitudes
//             spread evenly over SO(3) (E[R] = 0 under the Haar measure), 3
//             for a constant encoder; a prior against collapse (any model);
//   rotate    mean ||encode(rot_phi x) - R_z(phi) encode(x)||_F^2 over the
//             window's frames, phi uniform in [-pi, pi) (torch's generator):
//             turning the image about its centre turns the scene about the
//             camera axis (inertial z), exact for the geometry, approximate
//             for the shading (the light is off axis). It ties the latent's
//             inertial frame to the camera across attitudes far apart.
// Terms with weight 0 are computed without gradient (reported only).
// Images (N, 3, H, W) turned about their centre so that they show the scene
// after the rotation R_z(phi) about the camera axis (image right = inertial
// +x, image down = inertial -y, docs/datasets.md): out(p) = in(M p) with
// M = [[cos, -sin], [sin, cos]] in (right, down) coordinates; bilinear, zero
// (black) outside.
torch::Tensor rotate_images_about_camera_axis(const torch::Tensor& images, const torch::Tensor& phi);

// R_z(phi), (N) -> (N, 3, 3).
torch::Tensor rotation_about_z(const torch::Tensor& phi);

// With report_unused false, the decoder terms (ae, dyn) of weight 0 are not
// computed at all (reported as 0): a stage that trains the encoder alone
// then runs no decoder.
LossTerms compute_losses(SequenceModel& model, const torch::Tensor& windows, const LossWeights& weights,
                         bool report_unused = true);

}  // namespace rbd::trainer
