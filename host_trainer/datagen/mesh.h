// Triangle meshes of the bodies, built from boxes and cylinders, with flat
// per-triangle colours and outward normals (body frame).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <vector>

namespace rbd::datagen {

using Colour = Eigen::Vector3d;  // linear RGB in [0, 1]

struct Triangle {
  std::array<Eigen::Vector3d, 3> vertex_body;  // counter-clockwise seen from outside
  Eigen::Vector3d normal_body;                 // outward unit normal
  Colour colour;
};

struct Mesh {
  std::vector<Triangle> triangles;
  // Radius of the smallest origin-centred sphere containing every vertex.
  double bounding_radius() const;
};

// Face order of box colours: +x, -x, +y, -y, +z, -z.
using BoxColours = std::array<Colour, 6>;

// An axis-aligned box centred at `centre` with half-extents `half`.
void add_box(Mesh& mesh, const Eigen::Vector3d& centre, const Eigen::Vector3d& half, const BoxColours& colours);
void add_box(Mesh& mesh, const Eigen::Vector3d& centre, const Eigen::Vector3d& half, const Colour& colour);

// A closed cylinder (a `sides`-gon prism) centred at `centre` whose axis is
// body axis `axis` (0 = x, 1 = y, 2 = z).
void add_cylinder(Mesh& mesh, const Eigen::Vector3d& centre, int axis, double radius, double half_length, int sides,
                  const Colour& side_colour, const Colour& cap_colour_plus, const Colour& cap_colour_minus);

}  // namespace rbd::datagen
