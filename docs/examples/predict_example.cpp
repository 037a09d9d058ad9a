// Two camera frames -> attitude, rate, momentum -> 30 predicted attitudes.
#include <cstdio>
#include "rbd/predictor.h"

alignas(4) static std::uint8_t arena[32 * 1024];

int predict(const std::uint8_t* model_bytes, std::size_t model_size,
            const std::uint8_t* frame0, const std::uint8_t* frame1, std::size_t image_bytes) {
  rbd::Model model;
  rbd::ModelCheck why;
  if (rbd::load_model(model_bytes, model_size, &model, &why) != rbd::Status::kOk) {
    std::printf("bad model: %s\n", why.reason);
    return 1;
  }
  rbd::Predictor predictor;
  rbd::EstimatedState now;
  rbd::RigidBodyState future[30];
  if (predictor.init(model, arena, sizeof arena) != rbd::Status::kOk ||
      predictor.estimate_state(frame0, frame1, image_bytes, &now) != rbd::Status::kOk ||
      predictor.rollout(now.state(), 30, future, 30) != rbd::Status::kOk) {
    return 1;
  }
  std::printf("omega = %f %f %f rad/s, q(t+30) w = %f\n", now.omega_body.x, now.omega_body.y,
              now.omega_body.z, future[29].inertial_q_body.w);
  return 0;
}
