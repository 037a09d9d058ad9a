#include "mesh.h"

#include <algorithm>
#include <cmath>

namespace rbd::datagen {
namespace {

void add_triangle(Mesh& mesh, const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
                  const Colour& colour) {
  const Eigen::Vector3d n = (b - a).cross(c - a).normalized();
  mesh.triangles.push_back({{a, b, c}, n, colour});
}

// A planar quad a-b-c-d, counter-clockwise seen from outside.
void add_quad(Mesh& mesh, const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
              const Eigen::Vector3d& d, const Colour& colour) {
  add_triangle(mesh, a, b, c, colour);
  add_triangle(mesh, a, c, d, colour);
}

}  // namespace

double Mesh::bounding_radius() const {
  double r = 0.0;
  for (const Triangle& t : triangles) {
    for (const Eigen::Vector3d& v : t.vertex_body) {
      r = std::max(r, v.norm());
    }
  }
  return r;
}

void add_box(Mesh& mesh, const Eigen::Vector3d& c, const Eigen::Vector3d& h, const BoxColours& colours) {
  // For each axis k and sign s, the face at c + s h_k e_k, its two in-plane
  // axes (i, j) ordered so that e_i x e_j = s e_k (outward).
  for (int k = 0; k < 3; ++k) {
    for (int s = 0; s < 2; ++s) {
      const double sign = s == 0 ? 1.0 : -1.0;
      int i = (k + 1) % 3;
      int j = (k + 2) % 3;
      if (sign < 0.0) {
        std::swap(i, j);
      }
      Eigen::Vector3d ei = Eigen::Vector3d::Zero();
      Eigen::Vector3d ej = Eigen::Vector3d::Zero();
      Eigen::Vector3d ek = Eigen::Vector3d::Zero();
      ei[i] = h[i];
      ej[j] = h[j];
      ek[k] = sign * h[k];
      const Eigen::Vector3d f = c + ek;
      add_quad(mesh, f - ei - ej, f + ei - ej, f + ei + ej, f - ei + ej, colours[static_cast<std::size_t>(2 * k + s)]);
    }
  }
}

void add_box(Mesh& mesh, const Eigen::Vector3d& centre, const Eigen::Vector3d& half, const Colour& colour) {
  add_box(mesh, centre, half, BoxColours{colour, colour, colour, colour, colour, colour});
}

void add_cylinder(Mesh& mesh, const Eigen::Vector3d& centre, int axis, double radius, double half_length, int sides,
                  const Colour& side_colour, const Colour& cap_plus, const Colour& cap_minus) {
  const int i = (axis + 1) % 3;
  const int j = (axis + 2) % 3;
  Eigen::Vector3d along = Eigen::Vector3d::Zero();
  along[axis] = half_length;
  auto rim = [&](int n, double sign) {
    // The angle comes from an exact rational fraction of a turn; std::cos
    // and std::sin are only used on the host to build the shape once.
    const double a = 2.0 * M_PI * static_cast<double>(n % sides) / static_cast<double>(sides);
    Eigen::Vector3d p = centre + sign * along;
    p[i] += radius * std::cos(a);
    p[j] += radius * std::sin(a);
    return p;
  };
  const Eigen::Vector3d top = centre + along;
  const Eigen::Vector3d bottom = centre - along;
  for (int n = 0; n < sides; ++n) {
    add_quad(mesh, rim(n, -1.0), rim(n + 1, -1.0), rim(n + 1, 1.0), rim(n, 1.0), side_colour);
    add_triangle(mesh, top, rim(n, 1.0), rim(n + 1, 1.0), cap_plus);
    add_triangle(mesh, bottom, rim(n + 1, -1.0), rim(n, -1.0), cap_minus);
  }
}

}  // namespace rbd::datagen
