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

#include "so3_torch.h"

namespace rbd::trainer {

enum class ModelKind { kSo3, kLstm, kNode, kHgn };
ModelKind parse_model_kind(const std::string& name);  // "so3" | "lstm" | "node" | "hgn"; throws otherwise
std::string model_kind_name(ModelKind kind);

// 28x28 RGB in [0,1] (N, 3, 28, 28) -> z in R^6 (N, 6). REFERENCE-NOTES "Network".
// `width` multiplies the channels of the four convolutions (16, 16, 32, 32)
// and the first dense layer's outputs (120); width 1 is the paper's network.
class EncoderImpl : public torch::nn::Module {
 public:
  explicit EncoderImpl(std::int64_t width = 1);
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
  // Sets J to `J_new` (3, 3, positive definite, any scale: J is normalised
  // to trace 1); J goes on learning.
  void set(const torch::Tensor& J_new);
  // set(J_fixed), and stops J's training (no gradient reaches it).
  void fix(const torch::Tensor& J_fixed);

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
  // encoder_width: EncoderImpl's width (1: the paper's encoder).
  SequenceModel(ModelKind kind, double dt, std::int64_t substeps, std::int64_t encoder_width = 1);
  ModelKind kind() const { return kind_; }
  double dt() const { return dt_; }
  std::int64_t substeps() const { return substeps_; }

  // (N, 3, H, W) in [0,1] -> inertial_R_body (N, 3, 3).
  torch::Tensor encode(const torch::Tensor& images);
  // (N, 3, 3) -> (N, 3, 28, 28).
  torch::Tensor decode(const torch::Tensor& inertial_R_body);
  // From the encoded frames 0 and 1 (B, 3, 3) each, the latent rotations of
  // frames 1 .. n_steps. With stride s the frames are s dt apart: frames 0
  // and 1 are the times 0 and s dt, the outputs s dt apart (so3 and node;
  // the lstm has no time step and takes s = 1 only).
  LatentRollout predict(const torch::Tensor& R0, const torch::Tensor& R1, std::int64_t n_steps,
                        std::int64_t stride = 1);
  // From the encoded frames 0 .. N-1 (B, N, 3, 3), N >= 3, dt apart, the
  // latent rotations of frames N .. N + n_steps - 1 (B, n_steps, 3, 3): the
  // state seen over N frames (docs/evaluation.md, "Observed frames").
  //   so3   the torque-free trajectory under J fitted to them
  //         (predict_after_fit; no gradient);
  //   lstm  reads the N encodings, then its own predictions (its warm-up);
  //   node  its initial state fitted to the N encodings through its own flow
  //         by least squares (kNodeFitIterations Levenberg-Marquardt steps on
  //         the state alone, the network held), then its rollout, with
  //         gradient to the network.
  virtual torch::Tensor predict_observed(const torch::Tensor& R_obs, std::int64_t n_steps) = 0;
  // The learned J (so3) or an undefined tensor.
  virtual torch::Tensor inertia() { return {}; }
  // Fixes J (so3; InertiaImpl::fix); the baselines throw.
  virtual void fix_inertia(const torch::Tensor& J);
  // Sets J and leaves it learning (so3; InertiaImpl::set); the baselines throw.
  virtual void set_inertia(const torch::Tensor& J);

 protected:
  // predict's work, stride >= 1 checked.
  virtual LatentRollout predict_frames(const torch::Tensor& R0, const torch::Tensor& R1, std::int64_t n_steps,
                                       std::int64_t stride) = 0;

  ModelKind kind_;
  double dt_;
  std::int64_t substeps_;
  Encoder encoder_{nullptr};
  Decoder decoder_{nullptr};
};

// The node's state fit (predict_observed): Levenberg-Marquardt steps on the
// 12 numbers of each trajectory's initial state, as fit_state's on the so3 model's.
constexpr int kNodeFitIterations = 10;

// so3, lstm or node; hgn is not a SequenceModel (hgn.h) and is refused.
std::shared_ptr<SequenceModel> make_model(ModelKind kind, double dt, std::int64_t substeps,
                                          std::int64_t encoder_width = 1);

struct LossWeights {
  double ae = 1.0;
  double dyn = 1.0;
  double latent_r = 1.0;
  double latent_pi = 1.0;
  double spread = 0.0;
  double rotate = 0.0;
  double consensus = 0.0;
  double conservation = 0.0;
  double fit = 0.0;
  // The chart term (compute_losses): the encoder pulled towards attitudes
  // given per frame (rbd-chart's, computed from the images alone).
  double chart = 0.0;
  // Frames per rollout (>= 3): dyn, latent_r, latent_pi and consensus cut the
  // window into chunks of this many frames, each rolled out from its own
  // first two; frames past the last whole chunk are left out of them. 0 (or
  // >= L): the whole window, the paper's.
  std::int64_t rollout_frames = 0;
  // Every term sees every frame_stride-th frame of the window only (frames
  // 0, s, 2s, ...; at least 3 must remain), with the time step s dt: the
  // frames the latent terms compare are s times further apart, so the
  // rotation between two of them is s times larger against the same encoder
  // error. 1: every frame, the paper's. rollout_frames counts kept frames.
  // (Torque-free attitude paths do not depend on the time unit: Pi -> k Pi,
  // t -> t / k gives the same path, so s dt only keeps Pi in the run's units.)
  std::int64_t frame_stride = 1;
  // The fit term's robust scale (fit_loss); 0: least squares.
  double fit_robust_scale = 0.0;
  // The fit term's starts per window (fit_loss); 1: the chord from frame 0.
  std::int64_t fit_starts = 1;
  // The fit term per unit of each window's motion (fit_loss per_motion).
  bool fit_per_motion = false;
  // The ae term trains the decoder only: decode(R_ae) with R_ae detached, so
  // that a decoder learns the encoder's chart without pulling the encoder
  // off it (reconstruction alone does not identify the attitude).
  bool ae_decoder_only = false;
};

struct LossTerms {
  torch::Tensor ae, dyn, latent_r, latent_pi, spread, rotate, consensus, conservation, fit, chart, total;  // scalars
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
//   consensus mean ||R_ae_i - H_i||_F^2, i = 0 .. L-1, with H the best of
//             L-1 whole-window hypotheses (so3 only): hypothesis k rolls the
//             dynamics forward from frames (k, k+1) and backward from
//             (k+1, k) (torque-free motion reversed is torque-free motion with
//             Omega -> -Omega); the best is the one with the smallest median
//             frame error. Unlike latent_r, which trusts frames 0 and 1, a
//             frame that disagrees with the rest of its window is pulled to
//             the majority's trajectory.
//   conservation  the integrals of torque-free motion held constant over the
//             whole window (so3 only): with Omega_t = log(R_t^T R_t+1) / dt and
//             R_mid = (R_t + R_t+1) / 2, the inertial angular momentum
//             h_t = R_mid J Omega_t and the energy e_t = Omega_t . J Omega_t;
//             var_t(h) / mean_t |h|^2 + var_t(e) / mean_t e^2 per window. A
//             latent folded across a trajectory breaks it wherever the fold
//             is, however long the trajectory, unlike the rollouts, which
//             only see a fold inside their window.
//   fit       mean ||R_ae_i - R_fit_i||_F^2, i = 0 .. L-1, R_fit the torque-free
//             trajectory under the model's J that best fits the whole window:
//             its initial attitude and angular velocity are fitted to the
//             detached R_ae by kFitIterations Levenberg-Marquardt steps
//             (finite-difference Jacobian, in double) from R_ae_0 and the
//             rotation per frame of the chord from frame 0 to frame
//             max(1, (L-1)/4) (so3 only); with fit_starts = n > 1 also from
//             n-1 other pairs of adjacent frames, the lowest cost kept (see
//             fit_loss). Unlike latent_r, an encoder error of a few
//             degrees costs a few degrees, not the error of a momentum taken
//             from two frames and carried over the window.
//   chart     mean ||R_ae_i - R_chart_i||_F^2, i = 0 .. L-1, against the
//             attitudes chart_R (B, L_all, 3, 3) given per frame of the
//             windows (taken at frame_stride as the frames are): rbd-chart's
//             pseudo-attitudes, computed from the images without labels
//             (chart.h). Needs chart_R; 0 without it and weight 0.
// Terms with weight 0 are computed without gradient (reported only).
// Images (N, 3, H, W) turned about their centre so that they show the scene
// after the rotation R_z(phi) about the camera axis (image right = inertial
// +x, image down = inertial -y, docs/datasets.md): out(p) = in(M p) with
// M = [[cos, -sin], [sin, cos]] in (right, down) coordinates; bilinear, zero
// (black) outside.
torch::Tensor rotate_images_about_camera_axis(const torch::Tensor& images, const torch::Tensor& phi);

// The consensus term of compute_losses for encoded attitudes R_ae (B, L, 3, 3),
// L >= 3, under the model's dynamics (so3); the frames are `stride` dt apart
// (LossWeights::frame_stride), as for the two below.
torch::Tensor consensus_loss(SequenceModel& model, const torch::Tensor& R_ae, std::int64_t stride = 1);
// The conservation term for R_ae (B, L, 3, 3), L >= 3, under the model's J (so3).
torch::Tensor conservation_loss(SequenceModel& model, const torch::Tensor& R_ae, std::int64_t stride = 1);
// The fit term for R_ae (B, L, 3, 3), L >= 3 (so3).
constexpr int kFitIterations = 8;  // Levenberg-Marquardt steps
// robust_scale c > 0: each frame costs c log(1 + e / c) instead of
// e = ||R_ae - R_fit||_F^2 = 4 (1 - cos angle), in the fit and in the loss; a
// frame's weight is 1 / (1 + e / c): with c = 0.5, a third at 41 deg off, a
// ninth at 90 deg.
// starts n >= 1: the fit runs from n starts per window and keeps the one of
// lowest cost. Start 0 is frame 0 with the chord from frame 0 to frame
// max(1, (L-1)/4); start j >= 1 is the momentum of frames a_j, a_j + 1,
// a_j = round(j (L-2) / (n-1)), carried back to frame 0 under J, so a window
// whose first frames are wrong still has a start near its trajectory.
// per_motion: each window's mean cost divided by its mean squared step
// ||R_ae_i+1 - R_ae_i||_F^2 (gradient through both), so a latent that moves
// less than the body does not fit better for it.
torch::Tensor fit_loss(SequenceModel& model, const torch::Tensor& R_ae, std::int64_t stride = 1,
                       double robust_scale = 0.0, std::int64_t starts = 1, bool per_motion = false);

// The state at frame 0 of the torque-free trajectory under the model's J
// that best fits the encoded attitudes R_obs (B, N, 3, 3), N >= 3, of frames
// dt apart: the fit term's Levenberg-Marquardt fit (least squares, `starts`
// starts, in double), without gradient (so3). A state from N frames averages
// the encoder's error over them, where predict's two-frame momentum carries
// the error of one difference.
RigidBodyTensors fit_state(SequenceModel& model, const torch::Tensor& R_obs, std::int64_t starts = 4);
// The latent rotations of frames N .. N + n_steps - 1 (B, n_steps, 3, 3)
// rolled out from fit_state(R_obs) of frames 0 .. N-1, without gradient.
torch::Tensor predict_after_fit(SequenceModel& model, const torch::Tensor& R_obs, std::int64_t n_steps,
                                std::int64_t starts = 4);

// R_z(phi), (N) -> (N, 3, 3).
torch::Tensor rotation_about_z(const torch::Tensor& phi);

// With report_unused false, the decoder terms (ae, dyn) of weight 0 are not
// computed at all (reported as 0): a stage that trains the encoder alone
// then runs no decoder.
// chart_R: the chart term's attitudes per frame of the windows (B, L, 3, 3),
// undefined when no chart is given (then the chart weight must be 0).
LossTerms compute_losses(SequenceModel& model, const torch::Tensor& windows, const LossWeights& weights,
                         bool report_unused = true, const torch::Tensor& chart_R = torch::Tensor());

}  // namespace rbd::trainer
