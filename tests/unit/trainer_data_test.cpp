// Dataset reading (clear errors on missing or mismatched files), the split
// by trajectory, and the comparison of learned with true quantities
// (principal moments, attitude alignment).
#include <gtest/gtest.h>

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <set>
#include <stdexcept>
#include <string>

#include "alignment.h"
#include "dataset.h"
#include "npy.h"
#include "test_support.h"
#include "train.h"
#include "trainer_test_data.h"

namespace {
namespace fs = std::filesystem;
namespace tr = rbd::trainer;

class DatasetFiles : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = (fs::temp_directory_path() / ("rbd_trainer_data_" + std::to_string(::getpid()) + "_" +
                                         ::testing::UnitTest::GetInstance()->current_test_info()->name()))
               .string();
    fs::remove_all(dir_);
    rbd_test::TinyDataset spec;
    spec.n = 5;
    spec.steps = 4;
    rbd_test::write_tiny_dataset(dir_, spec);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // The message of the exception that opening the dataset throws.
  std::string open_error() {
    try {
      tr::Dataset d(dir_);
    } catch (const std::runtime_error& e) {
      return e.what();
    }
    return "";
  }
  std::string dir_;
};

TEST_F(DatasetFiles, OpensAConsistentDataset) {
  const tr::Dataset d(dir_);
  EXPECT_EQ(d.trajectories(), 5);
  EXPECT_EQ(d.frames(), 5);
  EXPECT_EQ(d.meta().J[4], 2.0);
  EXPECT_DOUBLE_EQ(d.meta().dt, 0.02);
  const double* q = d.inertial_q_body(4, 4);
  EXPECT_NEAR(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3], 1.0, 1e-6);
  // The image is the renderer's function of the stored rotation.
  std::vector<std::uint8_t> expected(28 * 28 * 3);
  const rbd::Quat qf{static_cast<float>(q[0]), static_cast<float>(q[1]), static_cast<float>(q[2]), static_cast<float>(q[3])};
  rbd_test::render_axes(rbd::quat_to_matrix(qf), expected.data());
  EXPECT_EQ(std::vector<std::uint8_t>(d.image(4, 4), d.image(4, 4) + expected.size()), expected);
}

TEST_F(DatasetFiles, MissingFileNamesTheFile) {
  fs::remove(dir_ + "/quat.npy");
  const std::string e = open_error();
  EXPECT_NE(e.find("quat.npy"), std::string::npos) << e;
  EXPECT_NE(e.find("missing"), std::string::npos) << e;
}

TEST_F(DatasetFiles, MissingMetaIsClear) {
  fs::remove(dir_ + "/meta.json");
  const std::string e = open_error();
  EXPECT_NE(e.find("meta.json"), std::string::npos) << e;
  EXPECT_NE(e.find("missing"), std::string::npos) << e;
  fs::remove_all(dir_);
  EXPECT_NE(open_error().find("no such dataset directory"), std::string::npos);
}

TEST_F(DatasetFiles, WrongShapeNamesExpectedAndActual) {
  const std::vector<double> pi(5 * 5 * 4, 0.0);
  rbd::host::write_npy(dir_ + "/pi.npy", rbd::host::NpyDtype::kFloat64, {5, 5, 4}, pi.data(), pi.size() * 8);
  const std::string e = open_error();
  EXPECT_NE(e.find("pi.npy"), std::string::npos) << e;
  EXPECT_NE(e.find("(5, 5, 3)"), std::string::npos) << e;
  EXPECT_NE(e.find("(5, 5, 4)"), std::string::npos) << e;
}

TEST_F(DatasetFiles, FewerTrajectoriesThanMetaIsAnError) {
  const std::vector<std::uint8_t> img(4 * 5 * 28 * 28 * 3, 0);
  rbd::host::write_npy(dir_ + "/images.npy", rbd::host::NpyDtype::kUint8, {4, 5, 28, 28, 3}, img.data(), img.size());
  const std::string e = open_error();
  EXPECT_NE(e.find("images.npy"), std::string::npos) << e;
  EXPECT_NE(e.find("expected shape"), std::string::npos) << e;
}

TEST_F(DatasetFiles, WrongDtypeIsAnError) {
  const std::vector<float> omega(5 * 5 * 3, 0.0f);
  rbd::host::write_npy(dir_ + "/omega.npy", rbd::host::NpyDtype::kFloat32, {5, 5, 3}, omega.data(), omega.size() * 4);
  const std::string e = open_error();
  EXPECT_NE(e.find("omega.npy"), std::string::npos) << e;
  EXPECT_NE(e.find("<f8"), std::string::npos) << e;
}

TEST_F(DatasetFiles, BadMetaIsAnError) {
  std::ofstream(dir_ + "/meta.json") << R"({"format": "something-else", "version": 1})";
  EXPECT_NE(open_error().find("rbd-dataset"), std::string::npos);
  std::ofstream(dir_ + "/meta.json") << R"({"format": "rbd-dataset", "version": 1, "dt": 0.01, "steps": 4,
      "n": 5, "image": [28, 28, 3], "J": [[1, 0], [0, 1]]})";
  EXPECT_NE(open_error().find("3x3"), std::string::npos);
  std::ofstream(dir_ + "/meta.json") << "{ not json";
  EXPECT_NE(open_error().find("not valid JSON"), std::string::npos);
}

TEST_F(DatasetFiles, TrainerReportsDataErrors) {
  fs::remove(dir_ + "/images.npy");
  tr::TrainOptions o;
  o.data_dir = dir_;
  o.out_dir = dir_ + "/run";
  o.progress = false;
  try {
    tr::run_training(o);
    FAIL() << "training on a broken dataset did not fail";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("images.npy"), std::string::npos) << e.what();
  }
}

TEST(Split, ByTrajectorySeededDisjointComplete) {
  const tr::Split a = tr::make_split(1000, 7), b = tr::make_split(1000, 7), c = tr::make_split(1000, 8);
  EXPECT_EQ(a.train, b.train);
  EXPECT_EQ(a.test, b.test);
  EXPECT_NE(a.test, c.test);
  EXPECT_EQ(a.test.size(), 200u);
  EXPECT_EQ(a.val.size(), 80u);
  EXPECT_EQ(a.train.size(), 720u);
  std::set<std::int64_t> all(a.train.begin(), a.train.end());
  all.insert(a.val.begin(), a.val.end());
  all.insert(a.test.begin(), a.test.end());
  EXPECT_EQ(all.size(), 1000u);
  EXPECT_EQ(*all.rbegin(), 999);
  const tr::Split round_trip = tr::split_from_json(tr::split_to_json(a));
  EXPECT_EQ(round_trip.val, a.val);
  EXPECT_THROW(tr::make_split(2, 0), std::runtime_error);
  const tr::Split tiny = tr::make_split(3, 0);
  EXPECT_EQ(tiny.train.size() + tiny.val.size() + tiny.test.size(), 3u);
  EXPECT_FALSE(tiny.val.empty());
}

TEST(Alignment, RecoversFixedFrameChanges) {
  std::mt19937_64 rng(3);
  const Eigen::Matrix3d A = rbd_test::random_quaternion(rng).toRotationMatrix();
  const Eigen::Matrix3d C = rbd_test::random_quaternion(rng).toRotationMatrix();
  std::vector<Eigen::Matrix3d> truth, latent;
  for (int i = 0; i < 200; ++i) {
    truth.push_back(rbd_test::random_quaternion(rng).toRotationMatrix());
    latent.push_back(A * truth.back() * C.transpose());
  }
  const rbd::host::AttitudeAlignment al = rbd::host::align_attitudes(latent, truth);
  EXPECT_LT(al.max_rad, 1e-6);
  // Perturbed latents: the error is the perturbation.
  latent[0] = latent[0] * Eigen::AngleAxisd(0.1, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const rbd::host::AttitudeAlignment al2 = rbd::host::align_attitudes(latent, truth);
  EXPECT_NEAR(al2.angle_error_rad[0], 0.1, 2e-3);
  EXPECT_NEAR(al2.max_rad, 0.1, 2e-3);
}

TEST(Alignment, UpToSymmetryForgivesHalfTurnsAboutPrincipalAxesOnly) {
  std::mt19937_64 rng(5);
  const Eigen::Matrix3d A = rbd_test::random_quaternion(rng).toRotationMatrix();
  const Eigen::Matrix3d C = rbd_test::random_quaternion(rng).toRotationMatrix();
  const Eigen::Matrix3d P = rbd_test::random_quaternion(rng).toRotationMatrix();  // J's principal axes
  const Eigen::Matrix3d J = P * Eigen::Vector3d(0.4, 1.4, 1.7).asDiagonal() * P.transpose();
  // Half a turn about principal axis 2 on a third of the frames, about axis 0
  // on another third: right everywhere up to switches the dynamics cannot see.
  const Eigen::Matrix3d half_turn_2 = P * Eigen::Vector3d(-1, -1, 1).asDiagonal() * P.transpose();
  const Eigen::Matrix3d half_turn_0 = P * Eigen::Vector3d(1, -1, -1).asDiagonal() * P.transpose();
  std::vector<Eigen::Matrix3d> truth, switched, wrong;
  for (int i = 0; i < 300; ++i) {
    truth.push_back(rbd_test::random_quaternion(rng).toRotationMatrix());
    const Eigen::Matrix3d S = i % 3 == 0 ? Eigen::Matrix3d::Identity() : (i % 3 == 1 ? half_turn_2 : half_turn_0);
    switched.push_back(A * truth.back() * S * C.transpose());
    // A quarter turn is no symmetry of J.
    wrong.push_back(A * truth.back() * (i % 2 ? Eigen::Matrix3d(Eigen::AngleAxisd(M_PI / 2, P.col(2))) : Eigen::Matrix3d::Identity()) *
                    C.transpose());
  }
  EXPECT_GT(rbd::host::align_attitudes(switched, truth).median_rad, 1.0);
  EXPECT_LT(rbd::host::align_attitudes_up_to_symmetry(switched, truth, J).max_rad, 1e-6);
  EXPECT_GT(rbd::host::align_attitudes_up_to_symmetry(wrong, truth, J).median_rad, 0.5);
}

TEST(Alignment, PrincipalMomentsIgnoreScaleAndFrame) {
  std::mt19937_64 rng(4);
  const Eigen::Matrix3d C = rbd_test::random_quaternion(rng).toRotationMatrix();
  const Eigen::Matrix3d J = Eigen::Vector3d(1.0, 3.0, 2.0).asDiagonal();
  const auto a = rbd::host::normalized_principal_moments(J);
  const auto b = rbd::host::normalized_principal_moments(0.37 * C.transpose() * J * C);
  EXPECT_NEAR(a[0], 1.0 / 3.0, 1e-12);
  EXPECT_NEAR(a[1], 2.0 / 3.0, 1e-12);
  EXPECT_EQ(a[2], 1.0);
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(a[static_cast<std::size_t>(i)], b[static_cast<std::size_t>(i)], 1e-12);
}

}  // namespace
