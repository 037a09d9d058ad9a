// rbd-rollout: integrate a torque-free rigid body with the flight runtime's
// RK4 and print the trajectory as a table.
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "rbd/dynamics.h"
#include "rbd/limits.h"
#include "rbd/so3.h"

namespace {

bool parse_floats(const std::string& text, std::size_t count, float* out) {
  std::size_t pos = 0;
  for (std::size_t i = 0; i < count; ++i) {
    const std::size_t comma = text.find(',', pos);
    const std::string item = text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
    char* end = nullptr;
    out[i] = std::strtof(item.c_str(), &end);
    if (item.empty() || end == nullptr || *end != '\0') {
      return false;
    }
    if ((comma == std::string::npos) != (i + 1 == count)) {
      return false;
    }
    pos = comma + 1;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "Integrate a torque-free rigid body in the flight runtime (float32, classical RK4 on (q, Pi))\n"
      "and print one row every --every steps: attitude quaternion (body -> inertial), body angular\n"
      "momentum Pi, kinetic energy and |Pi| with their relative drift from t = 0."};
  std::string inertia_text = "0.416667,1.416667,1.666667";
  std::string pi0_text = "0.5,50,0.5";
  std::string q0_text = "1,0,0,0";
  std::uint32_t steps = 1000;
  std::uint32_t every = 100;
  std::uint32_t substeps = 1;
  float dt = 1e-3f;
  app.add_option("--inertia", inertia_text, "principal moments J1,J2,J3 (J is diagonal in the body frame)")
      ->capture_default_str();
  app.add_option("--pi0", pi0_text, "initial body angular momentum Pi_x,Pi_y,Pi_z")->capture_default_str();
  app.add_option("--q0", q0_text, "initial attitude quaternion w,x,y,z (normalised)")->capture_default_str();
  app.add_option("--steps", steps, "number of output steps")
      ->check(CLI::Range(1u, rbd::kMaxRolloutSteps))
      ->capture_default_str();
  app.add_option("--every", every, "print every N-th step")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--dt", dt, "output step in seconds")->check(CLI::PositiveNumber)->capture_default_str();
  app.add_option("--substeps", substeps, "RK4 steps per output step")
      ->check(CLI::Range(1u, rbd::kMaxSubsteps))
      ->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  float J_diag[3];
  float pi0[3];
  float q0[4];
  if (!parse_floats(inertia_text, 3, J_diag) || !parse_floats(pi0_text, 3, pi0) || !parse_floats(q0_text, 4, q0)) {
    std::fprintf(stderr, "rbd-rollout: --inertia and --pi0 take 3 comma-separated numbers, --q0 takes 4\n");
    return 2;
  }
  const rbd::Mat3 J{{{J_diag[0], 0.0f, 0.0f}, {0.0f, J_diag[1], 0.0f}, {0.0f, 0.0f, J_diag[2]}}};
  rbd::Inertia inertia{};
  rbd::Status st = rbd::make_inertia(J, &inertia);
  if (!rbd::ok(st)) {
    std::fprintf(stderr, "rbd-rollout: bad --inertia: %s\n", rbd::status_name(st));
    return 2;
  }
  rbd::RigidBodyState initial{};
  st = rbd::quat_normalize({q0[0], q0[1], q0[2], q0[3]}, &initial.inertial_q_body);
  if (!rbd::ok(st)) {
    std::fprintf(stderr, "rbd-rollout: bad --q0: %s\n", rbd::status_name(st));
    return 2;
  }
  initial.pi_body = {pi0[0], pi0[1], pi0[2]};

  std::vector<rbd::RigidBodyState> trajectory(steps);
  st = rbd::rollout(initial, inertia, {dt, substeps}, steps, trajectory.data(), steps);
  if (!rbd::ok(st)) {
    std::fprintf(stderr, "rbd-rollout: rollout failed: %s\n", rbd::status_name(st));
    return 1;
  }

  const float energy0 = rbd::kinetic_energy(initial.pi_body, inertia.J_inv);
  const float casimir0 = rbd::casimir_norm(initial.pi_body);
  std::printf("J = diag(%g, %g, %g), dt = %g s, %u sub-step(s), |Pi0| = %g, energy0 = %g\n", J_diag[0], J_diag[1],
              J_diag[2], static_cast<double>(dt), substeps, static_cast<double>(casimir0),
              static_cast<double>(energy0));
  std::printf("%6s %7s | %8s %8s %8s %8s | %8s %8s %8s | %10s %10s\n", "step", "t [s]", "q_w", "q_x", "q_y", "q_z",
              "Pi_x", "Pi_y", "Pi_z", "dE/E0", "d|Pi|/|Pi|");
  auto print_row = [&](std::uint32_t step, const rbd::RigidBodyState& s) {
    const float e = rbd::kinetic_energy(s.pi_body, inertia.J_inv);
    const float c = rbd::casimir_norm(s.pi_body);
    const rbd::Quat& q = s.inertial_q_body;
    std::printf("%6u %7.3f | %8.4f %8.4f %8.4f %8.4f | %8.3f %8.3f %8.3f | %10.2e %10.2e\n", step,
                static_cast<double>(step) * static_cast<double>(dt), static_cast<double>(q.w),
                static_cast<double>(q.x), static_cast<double>(q.y), static_cast<double>(q.z),
                static_cast<double>(s.pi_body.x), static_cast<double>(s.pi_body.y),
                static_cast<double>(s.pi_body.z), static_cast<double>((e - energy0) / energy0),
                static_cast<double>((c - casimir0) / casimir0));
  };
  print_row(0, initial);
  for (std::uint32_t i = every; i <= steps; i += every) {
    print_row(i, trajectory[i - 1]);
  }
  return 0;
}
