// The exact-hex dump of a prediction (`rbd-predict --dump`, the golden
// vectors in tests/golden/): both frames' latent 6-vectors, R, q, Omega and
// Pi at frame 0, every rolled-out state, and every decoded image, as float
// bit patterns and image bytes. Heap-free and printf-free, so the same code
// can run wherever the runtime runs; the caller supplies the buffers and a
// sink `void(const char* text, std::size_t length)`.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

#include "rbd/predictor.h"
#include "rbd/so3.h"

namespace rbd::tools {

template <typename Sink>
class HexWriter {
 public:
  explicit HexWriter(Sink& sink) : sink_(sink) {}
  void text(const char* s) { sink_(s, std::strlen(s)); }
  void number(std::uint32_t v) {
    char buf[11];
    std::size_t n = 0;
    do {
      buf[sizeof buf - 1 - n++] = static_cast<char>('0' + v % 10u);
      v /= 10u;
    } while (v != 0u && n < sizeof buf);
    sink_(buf + sizeof buf - n, n);
  }
  void floats(const float* v, std::size_t count) {
    for (std::size_t i = 0; i < count; ++i) {
      std::uint32_t bits = 0;
      std::memcpy(&bits, &v[i], sizeof bits);
      char buf[9];
      buf[0] = ' ';
      for (int k = 0; k < 8; ++k) {
        buf[1 + k] = kDigits[(bits >> (28 - 4 * k)) & 15u];
      }
      sink_(buf, sizeof buf);
    }
  }
  void bytes(const std::uint8_t* b, std::size_t count) {
    char buf[2];
    for (std::size_t i = 0; i < count; ++i) {
      buf[0] = kDigits[b[i] >> 4];
      buf[1] = kDigits[b[i] & 15u];
      sink_(buf, 2);
    }
  }

 private:
  static constexpr const char* kDigits = "0123456789abcdef";
  Sink& sink_;
};

// Estimates the state from frames 0 and 1, rolls out `states` states
// (frames 1 .. states) into `future`, decodes each into `image` (when the
// model has a decoder) and writes everything to `sink`.
template <typename Sink>
rbd::Status predict_and_dump(rbd::Predictor& predictor, const rbd::Model& model, const std::uint8_t* frame0,
                             const std::uint8_t* frame1, std::size_t image_bytes, std::uint32_t states,
                             rbd::RigidBodyState* future, std::uint8_t* image, Sink& sink) {
  HexWriter<Sink> out(sink);
  float latent0[6];
  float latent1[6];
  rbd::Mat3 R{};
  rbd::EstimatedState s{};
  rbd::Status st = predictor.encode(frame0, image_bytes, &R, latent0);
  if (rbd::ok(st)) st = predictor.encode(frame1, image_bytes, &R, latent1);
  if (rbd::ok(st)) st = predictor.estimate_state(frame0, frame1, image_bytes, &s);
  if (rbd::ok(st)) st = predictor.rollout(s.state(), states, future, states);
  if (!rbd::ok(st)) {
    return st;
  }
  const float q0[4] = {s.inertial_q_body.w, s.inertial_q_body.x, s.inertial_q_body.y, s.inertial_q_body.z};
  const float w0[3] = {s.omega_body.x, s.omega_body.y, s.omega_body.z};
  const float p0[3] = {s.pi_body.x, s.pi_body.y, s.pi_body.z};
  out.text("latent0");
  out.floats(latent0, 6);
  out.text("\nlatent1");
  out.floats(latent1, 6);
  out.text("\nR0");
  out.floats(&s.inertial_R_body.m[0][0], 9);
  out.text("\nq0");
  out.floats(q0, 4);
  out.text("\nomega0");
  out.floats(w0, 3);
  out.text("\npi0");
  out.floats(p0, 3);
  out.text("\n");
  for (std::uint32_t k = 0; k < states; ++k) {
    const rbd::Quat& q = future[k].inertial_q_body;
    const float v[7] = {q.w, q.x, q.y, q.z, future[k].pi_body.x, future[k].pi_body.y, future[k].pi_body.z};
    out.text("state ");
    out.number(k + 1u);
    out.floats(v, 7);
    out.text("\n");
  }
  if (model.has_decoder) {
    for (std::uint32_t k = 0; k < states; ++k) {
      st = predictor.decode(rbd::quat_to_matrix(future[k].inertial_q_body), image, image_bytes);
      if (!rbd::ok(st)) {
        return st;
      }
      out.text("image ");
      out.number(k + 1u);
      out.text(" ");
      out.bytes(image, image_bytes);
      out.text("\n");
    }
  }
  return rbd::Status::kOk;
}

}  // namespace rbd::tools
