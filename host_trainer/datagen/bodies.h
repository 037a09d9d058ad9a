// The six rotating bodies of the datasets: shape (for rendering) and
// moment of inertia J (for the dynamics), with where J comes from.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "mesh.h"

namespace rbd::datagen {

struct Body {
  std::string name;         // cube, prism, cube-nonuniform, prism-nonuniform, calipso, cloudsat
  std::string description;  // one line
  Mesh mesh;                // body frame
  Eigen::Matrix3d J;        // moment of inertia in the body frame (mass 1 unless stated)
  std::string J_source;     // how J was obtained
  std::string mass_model;   // the explicit mass distribution, where J was computed from one
  // Whether some mass distribution has this J: its principal moments obey
  // the triangle inequality J1 + J2 >= J3 (J1 + J2 - J3 = 2 * integral of
  // rho z^2 in principal axes). Any symmetric positive definite J still
  // gives well-defined dynamics.
  bool physically_realisable = true;
};

// Names in a fixed order.
const std::vector<std::string>& body_names();

// Throws std::invalid_argument listing the valid names.
Body make_body(const std::string& name);

// Inertia of a solid box of mass m and full side lengths (a, b, c) about its
// centre, in its own axes: m/12 diag(b^2 + c^2, a^2 + c^2, a^2 + b^2).
Eigen::Matrix3d solid_box_inertia(double mass, const Eigen::Vector3d& sides);

// Parallel-axis term of a mass m at offset p: m (|p|^2 I - p p^T).
Eigen::Matrix3d point_offset_inertia(double mass, const Eigen::Vector3d& p);

// The face colours of the cube and prism, in mesh face order (+x, -x, +y, -y, +z, -z).
const BoxColours& box_face_colours();

}  // namespace rbd::datagen
