#include "bodies.h"

#include <Eigen/Eigenvalues>
#include <sstream>
#include <stdexcept>

namespace rbd::datagen {
namespace {

const Colour kRed(1.0, 0.0, 0.0);
const Colour kGreen(0.0, 1.0, 0.0);
const Colour kBlue(0.0, 0.0, 1.0);
const Colour kCyan(0.0, 1.0, 1.0);
const Colour kMagenta(1.0, 0.0, 1.0);
const Colour kYellow(1.0, 1.0, 0.0);

// Satellite materials.
const Colour kGoldFoil(0.85, 0.62, 0.18);
const Colour kSilver(0.78, 0.78, 0.82);
const Colour kSolarCell(0.08, 0.14, 0.55);
const Colour kPanelBack(0.55, 0.55, 0.6);
const Colour kWhite(0.95, 0.95, 0.92);
const Colour kDark(0.12, 0.12, 0.14);
const Colour kOrange(0.95, 0.45, 0.1);

std::string format_vector(const Eigen::Vector3d& v) {
  std::ostringstream s;
  s << "(" << v.x() << ", " << v.y() << ", " << v.z() << ")";
  return s.str();
}

// A box of uniform density rho0 with pairs of small cubic inclusions of
// density rho1 at +-p_k. Each pair is symmetric about the centre, so the
// centre of mass stays at the geometric centre, while the off-diagonal
// terms -m p p^T turn the principal axes away from the box axes. J is
// normalised to total mass 1.
struct NonUniformBox {
  Eigen::Vector3d sides;
  double inclusion_side;
  double density_ratio;  // rho1 / rho0
  std::vector<Eigen::Vector3d> inclusion_centres;  // one of each +-p pair

  Eigen::Matrix3d inertia(std::string* description) const {
    const double rho0 = 1.0;
    const double box_volume = sides.prod();
    const double cube_volume = inclusion_side * inclusion_side * inclusion_side;
    const double excess_mass = (density_ratio - 1.0) * rho0 * cube_volume;  // per inclusion
    Eigen::Matrix3d J = solid_box_inertia(rho0 * box_volume, sides);
    double mass = rho0 * box_volume;
    for (const Eigen::Vector3d& p : inclusion_centres) {
      for (double sign : {1.0, -1.0}) {
        J += solid_box_inertia(excess_mass, Eigen::Vector3d::Constant(inclusion_side)) +
             point_offset_inertia(excess_mass, sign * p);
        mass += excess_mass;
      }
    }
    std::ostringstream s;
    s << "solid box " << sides.x() << " x " << sides.y() << " x " << sides.z() << " of density rho0, with "
      << 2 * inclusion_centres.size() << " cubic inclusions of side " << inclusion_side << " and density "
      << density_ratio << " rho0 centred at";
    for (const Eigen::Vector3d& p : inclusion_centres) {
      s << " +-" << format_vector(p);
    }
    s << "; centre of mass at the geometric centre; J = sum of solid-box inertias + parallel-axis terms, "
         "normalised to total mass 1";
    *description = s.str();
    return J / mass;
  }
};

Body make_box_body(const std::string& name, const Eigen::Vector3d& sides) {
  Body b;
  b.name = name;
  add_box(b.mesh, Eigen::Vector3d::Zero(), sides / 2.0, box_face_colours());
  return b;
}

Body cube() {
  Body b = make_box_body("cube", Eigen::Vector3d(2.0, 2.0, 2.0));
  b.description = "uniform-density cube with six face colours";
  b.J = Eigen::Matrix3d::Identity() / 3.0;
  b.J_source = "the paper's J0 = I/3 (any isotropic J gives the same motion)";
  b.mass_model = "uniform density";
  return b;
}

Body prism() {
  const Eigen::Vector3d sides(4.0, 2.0, 1.0);
  Body b = make_box_body("prism", sides);
  b.description = "uniform-density 4x2x1 rectangular prism with six face colours";
  b.J = solid_box_inertia(1.0, sides);
  b.J_source =
      "solid 4x2x1 box of mass 1: diag(5, 17, 20)/12; the paper prints it rounded as diag(0.42, 1.41, 1.67)";
  b.mass_model = "uniform density";
  return b;
}

Body cube_nonuniform() {
  Body b = make_box_body("cube-nonuniform", Eigen::Vector3d(2.0, 2.0, 2.0));
  b.description = "2x2x2 cube with dense inclusions (principal axes not the box axes), same look as the cube";
  const NonUniformBox model{Eigen::Vector3d(2.0, 2.0, 2.0), 0.5, 30.0,
                            {Eigen::Vector3d(0.6, 0.55, -0.6), Eigen::Vector3d(-0.55, 0.6, 0.5)}};
  b.J = model.inertia(&b.mass_model);
  b.J_source =
      "computed from the mass model below; the paper's printed J2 for this body has a negative determinant "
      "(not positive definite), so no mass distribution can have it";
  return b;
}

Body prism_nonuniform() {
  const Eigen::Vector3d sides(4.0, 2.0, 1.0);
  Body b = make_box_body("prism-nonuniform", sides);
  b.description = "4x2x1 prism with dense inclusions (principal axes not the box axes), same look as the prism";
  const NonUniformBox model{sides, 0.5, 25.0,
                            {Eigen::Vector3d(1.2, 0.65, 0.22), Eigen::Vector3d(0.6, 0.7, -0.22)}};
  b.J = model.inertia(&b.mass_model);
  b.J_source =
      "computed from the mass model below (the paper's J3 is positive definite but comes with no mass "
      "distribution, so it is not reproduced)";
  return b;
}

Body calipso() {
  Body b;
  b.name = "calipso";
  b.description = "CALIPSO-like satellite: gold bus, one long solar wing along +x, lidar telescope and imager on top";
  add_box(b.mesh, Eigen::Vector3d(0.0, 0.0, 0.0), Eigen::Vector3d(0.6, 0.5, 0.45),
          BoxColours{kGoldFoil, kSilver, kGoldFoil, kGoldFoil, kSilver, kGoldFoil});
  add_box(b.mesh, Eigen::Vector3d(0.75, 0.0, 0.0), Eigen::Vector3d(0.15, 0.05, 0.05), kSilver);  // yoke
  add_box(b.mesh, Eigen::Vector3d(1.5, 0.0, 0.0), Eigen::Vector3d(0.6, 0.45, 0.03),
          BoxColours{kPanelBack, kPanelBack, kPanelBack, kPanelBack, kSolarCell, kPanelBack});  // solar wing
  add_cylinder(b.mesh, Eigen::Vector3d(-0.15, 0.0, 0.68), 2, 0.35, 0.23, 20, kWhite, kDark, kWhite);  // lidar
  add_box(b.mesh, Eigen::Vector3d(0.38, -0.3, 0.56), Eigen::Vector3d(0.14, 0.12, 0.11), kOrange);  // imager
  b.J = Eigen::Vector3d(1.0 / 3.0, 0.5, 1.0).asDiagonal();
  b.J_source =
      "the paper's J4 = diag(0.33, 0.5, 1.0), i.e. J^-1 = diag(3, 2, 1), kept for comparability; note that "
      "1/3 + 1/2 < 1 breaks the triangle inequality of principal moments, so no real mass distribution has "
      "this J (the Euler equations are still well defined for it)";
  b.mass_model = "none: J is the paper's, not computed from the shape";
  return b;
}

Body cloudsat() {
  Body b;
  b.name = "cloudsat";
  b.description = "CloudSat-like satellite: silver bus, large radar dish on top, two unequal solar wings along x";
  add_box(b.mesh, Eigen::Vector3d(0.0, 0.0, 0.0), Eigen::Vector3d(0.45, 0.4, 0.5),
          BoxColours{kSilver, kSilver, kGoldFoil, kSilver, kSilver, kGoldFoil});
  add_cylinder(b.mesh, Eigen::Vector3d(0.0, 0.0, 0.58), 2, 0.85, 0.06, 24, kWhite, kWhite, kSilver);  // dish
  add_cylinder(b.mesh, Eigen::Vector3d(0.0, 0.0, 0.78), 2, 0.08, 0.14, 10, kDark, kDark, kDark);      // feed
  add_box(b.mesh, Eigen::Vector3d(1.2, 0.0, -0.1), Eigen::Vector3d(0.75, 0.35, 0.025),
          BoxColours{kPanelBack, kPanelBack, kPanelBack, kPanelBack, kSolarCell, kPanelBack});  // +x wing
  add_box(b.mesh, Eigen::Vector3d(-0.85, 0.0, -0.1), Eigen::Vector3d(0.4, 0.35, 0.025),
          BoxColours{kPanelBack, kPanelBack, kPanelBack, kPanelBack, kSolarCell, kPanelBack});  // -x wing
  add_box(b.mesh, Eigen::Vector3d(0.2, 0.48, -0.25), Eigen::Vector3d(0.14, 0.08, 0.14), kOrange);  // star tracker
  b.J = Eigen::Vector3d(1.0 / 3.0, 0.5, 1.0).asDiagonal();
  b.J_source =
      "the paper's J5 = diag(0.33, 0.5, 1.0), i.e. J^-1 = diag(3, 2, 1), kept for comparability; note that "
      "1/3 + 1/2 < 1 breaks the triangle inequality of principal moments, so no real mass distribution has "
      "this J (the Euler equations are still well defined for it)";
  b.mass_model = "none: J is the paper's, not computed from the shape";
  return b;
}

}  // namespace

const BoxColours& box_face_colours() {
  static const BoxColours colours{kRed, kCyan, kGreen, kMagenta, kBlue, kYellow};
  return colours;
}

const std::vector<std::string>& body_names() {
  static const std::vector<std::string> names{"cube", "prism", "cube-nonuniform", "prism-nonuniform", "calipso",
                                              "cloudsat"};
  return names;
}

bool satisfies_triangle_inequality(const Eigen::Matrix3d& J) {
  const Eigen::Vector3d m = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(J).eigenvalues();
  return m[0] + m[1] >= m[2] - 1e-12 * m[2];
}

Body make_body(const std::string& name) {
  Body b;
  if (name == "cube") b = cube();
  else if (name == "prism") b = prism();
  else if (name == "cube-nonuniform") b = cube_nonuniform();
  else if (name == "prism-nonuniform") b = prism_nonuniform();
  else if (name == "calipso") b = calipso();
  else if (name == "cloudsat") b = cloudsat();
  if (!b.name.empty()) {
    b.physically_realisable = satisfies_triangle_inequality(b.J);
    return b;
  }
  std::string valid;
  for (const std::string& n : body_names()) {
    valid += (valid.empty() ? "" : ", ") + n;
  }
  throw std::invalid_argument("unknown body '" + name + "' (valid: " + valid + ")");
}

Eigen::Matrix3d solid_box_inertia(double mass, const Eigen::Vector3d& s) {
  return (mass / 12.0) *
         Eigen::Vector3d(s.y() * s.y() + s.z() * s.z(), s.x() * s.x() + s.z() * s.z(), s.x() * s.x() + s.y() * s.y())
             .asDiagonal()
             .toDenseMatrix();
}

Eigen::Matrix3d point_offset_inertia(double mass, const Eigen::Vector3d& p) {
  return mass * (p.squaredNorm() * Eigen::Matrix3d::Identity() - p * p.transpose());
}

}  // namespace rbd::datagen
