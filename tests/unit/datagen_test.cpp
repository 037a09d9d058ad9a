// The dataset generator: images show exactly the stored states, the stored
// states obey the equations of motion, the random initial conditions are
// uniform and portable, and the output is byte-for-byte reproducible.
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <vector>

#include "bodies.h"
#include "generate.h"
#include "portable_random.h"
#include "render.h"
#include "simulate.h"
#include "test_support.h"

namespace {
namespace fs = std::filesystem;
using namespace rbd::datagen;

constexpr int kSize = 28;

std::vector<std::uint8_t> render(const Body& body, const Eigen::Quaterniond& q, const Colour* uniform = nullptr) {
  Renderer r(body.mesh, default_camera(body.mesh.bounding_radius()), kSize, 4);
  r.set_uniform_colour(uniform);
  std::vector<std::uint8_t> img(kSize * kSize * 3);
  r.render(q, img.data());
  return img;
}

double mean_abs_difference(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b) {
  double s = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    s += std::abs(static_cast<int>(a[i]) - static_cast<int>(b[i]));
  }
  return s / static_cast<double>(a.size());
}

TEST(Render, CubeShowsTheFaceThatLooksAtTheCamera) {
  const Body cube = make_body("cube");
  const Eigen::Vector3d towards_camera = Eigen::Vector3d::UnitZ();
  for (int face = 0; face < 6; ++face) {
    Eigen::Vector3d normal_body = Eigen::Vector3d::Zero();
    normal_body[face / 2] = face % 2 == 0 ? 1.0 : -1.0;
    // Attitude that turns this face's outward normal towards the camera.
    const Eigen::Quaterniond q = Eigen::Quaterniond::FromTwoVectors(normal_body, towards_camera);
    const std::vector<std::uint8_t> img = render(cube, q);
    const Colour& expected = box_face_colours()[static_cast<std::size_t>(face)];
    for (int y = 12; y <= 15; ++y) {
      for (int x = 12; x <= 15; ++x) {
        const std::uint8_t* px = &img[static_cast<std::size_t>((y * kSize + x) * 3)];
        for (int ch = 0; ch < 3; ++ch) {
          if (expected[ch] > 0.5) {
            EXPECT_GT(px[ch], 150) << "face " << face << " channel " << ch;
          } else {
            EXPECT_EQ(px[ch], 0) << "face " << face << " channel " << ch;
          }
        }
      }
    }
    // The background corners are black.
    EXPECT_EQ(img[0], 0);
    EXPECT_EQ(img[img.size() - 1], 0);
  }
}

TEST(Render, BoxSymmetriesGiveTheSameShapeButNotTheSameColours) {
  std::mt19937_64 rng(3);
  const Colour grey(0.7, 0.7, 0.7);
  for (const char* name : {"cube", "prism"}) {
    const Body body = make_body(name);
    // Rotations by pi about each body axis map the box onto itself.
    std::vector<Eigen::Quaterniond> symmetries = {Eigen::Quaterniond(0, 1, 0, 0), Eigen::Quaterniond(0, 0, 1, 0),
                                                  Eigen::Quaterniond(0, 0, 0, 1)};
    if (std::string(name) == "cube") {
      symmetries.emplace_back(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()));
      symmetries.emplace_back(Eigen::AngleAxisd(2 * M_PI / 3, Eigen::Vector3d(1, 1, 1).normalized()));
    }
    int differing_coloured = 0;
    int total = 0;
    for (int i = 0; i < 20; ++i) {
      const Eigen::Quaterniond q = rbd_test::random_quaternion(rng);
      for (const Eigen::Quaterniond& s : symmetries) {
        // R and R S: the same set of surfaces seen from the camera.
        EXPECT_EQ(render(body, q, &grey), render(body, q * s, &grey)) << name;
        differing_coloured += render(body, q) != render(body, q * s) ? 1 : 0;
        ++total;
      }
    }
    // With face colours the symmetric attitudes are told apart.
    EXPECT_EQ(differing_coloured, total) << name;
  }
}

TEST(Render, SatelliteFramesChangeWithOrientation) {
  std::mt19937_64 rng(4);
  for (const char* name : {"calipso", "cloudsat"}) {
    const Body body = make_body(name);
    double min_diff = 1e9;
    for (int i = 0; i < 20; ++i) {
      const Eigen::Quaterniond q = rbd_test::random_quaternion(rng);
      for (const auto& axis : {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, 0, 1)}) {
        // Half a turn about a body axis: a symmetry of the bus, not of the satellite.
        const Eigen::Quaterniond flipped = q * Eigen::Quaterniond(Eigen::AngleAxisd(M_PI, axis));
        min_diff = std::min(min_diff, mean_abs_difference(render(body, q), render(body, flipped)));
      }
      // The body is visible: a real share of the pixels is lit.
      const std::vector<std::uint8_t> img = render(body, q);
      int lit = 0;
      for (std::size_t p = 0; p < img.size(); p += 3) {
        lit += (img[p] + img[p + 1] + img[p + 2]) > 30 ? 1 : 0;
      }
      EXPECT_GT(lit, 25) << name;
    }
    std::cout << name << ": min mean |difference| between attitudes a half turn apart = " << min_diff << "\n";
    EXPECT_GT(min_diff, 0.5) << name;
  }
}

TEST(Render, WholeBodyStaysInView) {
  // No lit pixel on the image border at any of 2000 random attitudes.
  std::mt19937_64 rng(5);
  for (const std::string& name : body_names()) {
    const Body body = make_body(name);
    for (int i = 0; i < 300; ++i) {
      const std::vector<std::uint8_t> img = render(body, rbd_test::random_quaternion(rng));
      for (int k = 0; k < kSize; ++k) {
        for (const int p : {k, (kSize - 1) * kSize + k, k * kSize, k * kSize + kSize - 1}) {
          ASSERT_EQ(img[static_cast<std::size_t>(3 * p)] | img[static_cast<std::size_t>(3 * p + 1)] |
                        img[static_cast<std::size_t>(3 * p + 2)],
                    0)
              << name;
        }
      }
    }
  }
}

DatasetConfig small_config(const std::string& body, int threads) {
  DatasetConfig c;
  c.body = body;
  c.n = 6;
  c.steps = 100;
  c.seed = 42;
  c.threads = threads;
  return c;
}

TEST(Dataset, ImagesAreRenderedFromTheStoredQuaternions) {
  for (const char* name : {"prism-nonuniform", "cloudsat"}) {
    const Dataset d = generate(small_config(name, 2));
    Renderer r(d.body.mesh, d.camera, kSize, 4);
    std::vector<std::uint8_t> img(kSize * kSize * 3);
    const std::size_t frames = 101;
    for (std::size_t k = 0; k < 6 * frames; k += 7) {
      r.render(Eigen::Quaterniond(d.quat[4 * k], d.quat[4 * k + 1], d.quat[4 * k + 2], d.quat[4 * k + 3]), img.data());
      ASSERT_TRUE(std::equal(img.begin(), img.end(), d.images.begin() + static_cast<std::ptrdiff_t>(k * img.size())))
          << name << " frame " << k;
    }
  }
}

Eigen::Vector4d q_at(const Dataset& d, std::size_t k) { return {d.quat[4 * k], d.quat[4 * k + 1], d.quat[4 * k + 2], d.quat[4 * k + 3]}; }
Eigen::Vector3d v3_at(const std::vector<double>& a, std::size_t k) { return {a[3 * k], a[3 * k + 1], a[3 * k + 2]}; }

TEST(Dataset, StoredStatesObeyTheEquationsOfMotion) {
  double max_q_err = 0.0;
  double max_pi_err = 0.0;
  double max_energy = 0.0;
  double max_casimir = 0.0;
  for (const std::string& name : body_names()) {
    const Dataset d = generate(small_config(name, 1));
    const Eigen::Matrix3d J_inv = d.body.J.inverse();
    const double dt = d.config.dt;
    const std::size_t frames = 101;
    for (std::size_t i = 0; i < 6; ++i) {
      const std::size_t base = i * frames;
      const Eigen::Vector3d pi0 = v3_at(d.pi, base);
      EXPECT_NEAR(pi0.norm(), 50.0, 1e-12);
      const double e0 = kinetic_energy(pi0, J_inv);
      for (std::size_t t = 0; t < frames; ++t) {
        const Eigen::Vector3d pi = v3_at(d.pi, base + t);
        max_energy = std::max(max_energy, std::fabs(kinetic_energy(pi, J_inv) - e0) / e0);
        max_casimir = std::max(max_casimir, std::fabs(pi.norm() - 50.0) / 50.0);
        EXPECT_LT((v3_at(d.omega, base + t) - J_inv * pi).norm(), 1e-12 * (J_inv * pi).norm());
        EXPECT_NEAR(q_at(d, base + t).norm(), 1.0, 1e-14);
      }
      // Five-point central differences (error O(dt^4)) against the right-hand sides.
      for (std::size_t t = 2; t + 2 < frames; ++t) {
        const std::size_t k = base + t;
        const Eigen::Vector4d q_dot =
            (q_at(d, k - 2) - 8.0 * q_at(d, k - 1) + 8.0 * q_at(d, k + 1) - q_at(d, k + 2)) / (12.0 * dt);
        const Eigen::Vector3d pi_dot =
            (v3_at(d.pi, k - 2) - 8.0 * v3_at(d.pi, k - 1) + 8.0 * v3_at(d.pi, k + 1) - v3_at(d.pi, k + 2)) / (12.0 * dt);
        const Eigen::Vector4d q = q_at(d, k);
        const Eigen::Vector3d w = v3_at(d.omega, k);
        // 1/2 q (x) (0, Omega), Hamilton product, scalar first.
        const Eigen::Vector4d q_dot_ref =
            0.5 * Eigen::Vector4d(-q[1] * w.x() - q[2] * w.y() - q[3] * w.z(), q[0] * w.x() + q[2] * w.z() - q[3] * w.y(),
                                  q[0] * w.y() - q[1] * w.z() + q[3] * w.x(), q[0] * w.z() + q[1] * w.y() - q[2] * w.x());
        const Eigen::Vector3d pi = v3_at(d.pi, k);
        const Eigen::Vector3d pi_dot_ref = pi.cross(J_inv * pi);
        max_q_err = std::max(max_q_err, (q_dot - q_dot_ref).norm() / q_dot_ref.norm());
        max_pi_err = std::max(max_pi_err, (pi_dot - pi_dot_ref).norm() / std::max(pi_dot_ref.norm(), 1.0));
      }
    }
  }
  std::cout << "finite differences vs equations: max rel err q_dot " << max_q_err << ", Pi_dot " << max_pi_err
            << "; max rel drift energy " << max_energy << ", |Pi| " << max_casimir << "\n";
  EXPECT_LT(max_q_err, 1e-4);
  EXPECT_LT(max_pi_err, 1e-4);
  EXPECT_LT(max_energy, 1e-9);
  EXPECT_LT(max_casimir, 1e-9);
}

TEST(Dataset, TheHalfInTheKinematicsIsThere) {
  // The stored attitude advances by |Omega| dt per frame, not twice that:
  // compare with the rotation angle between consecutive frames.
  const Dataset d = generate(small_config("cube", 1));
  for (std::size_t k = 0; k < 100; ++k) {
    const Eigen::Quaterniond a(d.quat[4 * k], d.quat[4 * k + 1], d.quat[4 * k + 2], d.quat[4 * k + 3]);
    const Eigen::Quaterniond b(d.quat[4 * k + 4], d.quat[4 * k + 5], d.quat[4 * k + 6], d.quat[4 * k + 7]);
    const double angle = a.angularDistance(b);
    EXPECT_NEAR(angle, v3_at(d.omega, k).norm() * d.config.dt, 1e-9);  // cube: Omega constant
  }
}

TEST(PortableRandom, EngineIsTheStandardMt19937_64) {
  // The C++ standard fixes the 10000th output of a default-seeded mt19937_64.
  PortableRandom rng(5489u);
  for (int i = 0; i < 9999; ++i) {
    rng.raw();
  }
  EXPECT_EQ(rng.raw(), 9981545732273789042ull);
}

TEST(PortableRandom, VariatesAreUniformAndHaveGoldenBits) {
  PortableRandom rng(0);
  const int n = 200000;
  Eigen::Matrix3d mean_R = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d mean_R2 = Eigen::Matrix3d::Zero();
  Eigen::Vector3d mean_v = Eigen::Vector3d::Zero();
  Eigen::Vector3d mean_v2 = Eigen::Vector3d::Zero();
  rbd_test::BitHash hash;
  for (int i = 0; i < n; ++i) {
    const Eigen::Quaterniond q = rng.rotation();
    const Eigen::Vector3d v = rng.unit_vector();
    const Eigen::Matrix3d R = q.toRotationMatrix();
    mean_R += R / n;
    mean_R2 += R.cwiseProduct(R) / n;
    mean_v += v / n;
    mean_v2 += v.cwiseProduct(v) / n;
    EXPECT_GE(q.w(), 0.0);
    if (i < 1000) {
      for (double x : {q.w(), q.x(), q.y(), q.z(), v.x(), v.y(), v.z()}) {
        hash.add(static_cast<float>(x));
      }
    }
  }
  // Haar measure: E[R_ij] = 0, E[R_ij^2] = 1/3; uniform S^2: E[v] = 0, E[v_i^2] = 1/3.
  const double tol = 5.0 / std::sqrt(static_cast<double>(n));
  EXPECT_LT(mean_R.cwiseAbs().maxCoeff(), tol);
  EXPECT_LT((mean_R2.array() - 1.0 / 3.0).abs().maxCoeff(), tol);
  EXPECT_LT(mean_v.cwiseAbs().maxCoeff(), tol);
  EXPECT_LT((mean_v2.array() - 1.0 / 3.0).abs().maxCoeff(), tol);
  // Derived with + - * / sqrt only, so these bits hold on every standard library.
  std::printf("variate hash 0x%016llx\n", static_cast<unsigned long long>(hash.value()));
  EXPECT_EQ(hash.value(), 0x20a68d6ddb4efd8full);
}

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

TEST(Dataset, SameSeedGivesIdenticalFilesWhateverTheThreadCount) {
  const fs::path root = fs::temp_directory_path() / "rbd_datagen_repro";
  fs::remove_all(root);
  write_dataset(generate(small_config("calipso", 1)), (root / "a").string(), false);
  write_dataset(generate(small_config("calipso", 2)), (root / "b").string(), false);
  int files = 0;
  for (const char* f : {"images.npy", "quat.npy", "pi.npy", "omega.npy", "meta.json", "preview.png"}) {
    const std::string a = read_file(root / "a" / f);
    EXPECT_FALSE(a.empty()) << f;
    EXPECT_EQ(a, read_file(root / "b" / f)) << f;
    ++files;
  }
  EXPECT_EQ(files, 6);
  // A different seed gives different data.
  DatasetConfig other = small_config("calipso", 1);
  other.seed = 43;
  write_dataset(generate(other), (root / "c").string(), false);
  EXPECT_NE(read_file(root / "a" / "quat.npy"), read_file(root / "c" / "quat.npy"));
  // Refuses to overwrite without force.
  EXPECT_THROW(write_dataset(generate(other), (root / "c").string(), false), std::runtime_error);
  fs::remove_all(root);
}

TEST(Bodies, InertiaTensorsArePhysical) {
  for (const std::string& name : body_names()) {
    const Body b = make_body(name);
    EXPECT_LT((b.J - b.J.transpose()).cwiseAbs().maxCoeff(), 1e-15) << name;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(b.J);
    const Eigen::Vector3d m = eig.eigenvalues();
    EXPECT_GT(m[0], 0.0) << name;
    // Every real mass distribution has J1 + J2 >= J3 (J1 + J2 - J3 = 2 * integral of rho z^2 in
    // principal axes). The flag says whether the body's J passes.
    EXPECT_EQ(b.physically_realisable, m[0] + m[1] >= m[2] - 1e-12) << name;
  }
  // The paper's satellite J = diag(1/3, 1/2, 1) fails it (1/3 + 1/2 < 1); our computed ones pass.
  EXPECT_FALSE(make_body("calipso").physically_realisable);
  EXPECT_FALSE(make_body("cloudsat").physically_realisable);
  for (const char* name : {"cube", "prism", "cube-nonuniform", "prism-nonuniform"}) {
    EXPECT_TRUE(make_body(name).physically_realisable) << name;
  }
  // The uniform prism is the 4x2x1 box; the non-uniform bodies are not aligned with their boxes.
  EXPECT_NEAR(make_body("prism").J(1, 1), 17.0 / 12.0, 1e-15);
  for (const char* name : {"cube-nonuniform", "prism-nonuniform"}) {
    const Eigen::Matrix3d J = make_body(name).J;
    const double off = std::max({std::fabs(J(0, 1)), std::fabs(J(0, 2)), std::fabs(J(1, 2))});
    EXPECT_GT(off, 0.05 * J.diagonal().maxCoeff()) << name;
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(J);
    EXPECT_GT(eig.eigenvalues()[1] - eig.eigenvalues()[0], 0.05 * eig.eigenvalues()[2]) << name;  // triaxial
  }
  EXPECT_THROW(make_body("sphere"), std::invalid_argument);
}

}  // namespace
