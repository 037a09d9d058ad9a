// .npy writing/reading and crash-safe outputs of the host tools.
#include <gtest/gtest.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "atomic_output.h"
#include "npy.h"

namespace {
namespace fs = std::filesystem;
using rbd::host::NpyDtype;
using rbd::host::NpyFile;

class TempDir : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("rbd_host_io_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
                                        "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

TEST(Npy, HeaderIsVersion1AlignedTo64) {
  const std::string h = rbd::host::npy_header(NpyDtype::kFloat64, {1000, 101, 4});
  EXPECT_EQ(h.size() % 64, 0u);
  EXPECT_EQ(h.substr(0, 6), "\x93NUMPY");
  EXPECT_EQ(h[6], '\x01');
  EXPECT_EQ(h[7], '\x00');
  EXPECT_EQ(h.back(), '\n');
  EXPECT_NE(h.find("{'descr': '<f8', 'fortran_order': False, 'shape': (1000, 101, 4), }"), std::string::npos);
  EXPECT_NE(rbd::host::npy_header(NpyDtype::kUint8, {5}).find("'shape': (5,)"), std::string::npos);
}

TEST_F(TempDir, RoundTripsEveryDtype) {
  const std::vector<std::uint8_t> u8 = {0, 1, 2, 254, 255, 7};
  const std::vector<float> f32 = {1.5f, -2.0f, 3.25f, 0.0f};
  const std::vector<double> f64 = {1e-300, -2.5, 3.0, 4.0, 5.0, 6.0};
  rbd::host::write_npy(path("u8.npy"), NpyDtype::kUint8, {2, 3}, u8.data(), u8.size());
  rbd::host::write_npy(path("f32.npy"), NpyDtype::kFloat32, {4}, f32.data(), f32.size() * 4);
  rbd::host::write_npy(path("f64.npy"), NpyDtype::kFloat64, {3, 1, 2}, f64.data(), f64.size() * 8);
  const NpyFile a(path("u8.npy"));
  EXPECT_EQ(a.shape(), (std::vector<std::int64_t>{2, 3}));
  EXPECT_EQ(std::vector<std::uint8_t>(a.as_uint8(), a.as_uint8() + 6), u8);
  const NpyFile b(path("f32.npy"));
  EXPECT_EQ(std::vector<float>(b.as_float32(), b.as_float32() + 4), f32);
  NpyFile c(path("f64.npy"));
  EXPECT_EQ(std::vector<double>(c.as_float64(), c.as_float64() + 6), f64);
  EXPECT_NO_THROW(c.require_shape({3, -1, 2}));
  EXPECT_THROW(c.require_shape({3, 2}), std::runtime_error);
  EXPECT_THROW(c.as_uint8(), std::runtime_error);
  const NpyFile moved(std::move(c));
  EXPECT_EQ(moved.as_float64()[1], -2.5);
}

TEST_F(TempDir, RejectsBrokenFiles) {
  const std::vector<double> f64(10, 1.0);
  rbd::host::write_npy(path("ok.npy"), NpyDtype::kFloat64, {10}, f64.data(), 80);
  // Truncated data.
  fs::copy_file(path("ok.npy"), path("short.npy"));
  fs::resize_file(path("short.npy"), fs::file_size(path("ok.npy")) - 8);
  try {
    NpyFile f(path("short.npy"));
    FAIL() << "truncated file accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("truncated"), std::string::npos) << e.what();
  }
  // Not an npy file, missing file, wrong byte count on write.
  std::ofstream(path("text.npy")) << "hello world, not numpy";
  EXPECT_THROW(NpyFile(path("text.npy")), std::runtime_error);
  EXPECT_THROW(NpyFile(path("missing.npy")), std::runtime_error);
  EXPECT_THROW(rbd::host::write_npy(path("bad.npy"), NpyDtype::kFloat64, {3}, f64.data(), 16), std::runtime_error);
}

TEST_F(TempDir, StagingDirectoryAppearsOnlyWhenCommitted) {
  const std::string final_dir = path("dataset");
  {
    rbd::host::StagingDirectory staging(final_dir, false);
    std::ofstream(staging.file("a.txt")) << "x";
    EXPECT_FALSE(fs::exists(final_dir));
    // Destroyed without commit (an error path): nothing is left.
  }
  EXPECT_FALSE(fs::exists(final_dir));
  EXPECT_TRUE(fs::is_empty(dir_));
  {
    rbd::host::StagingDirectory staging(final_dir, false);
    std::ofstream(staging.file("a.txt")) << "first";
    staging.commit();
  }
  EXPECT_TRUE(fs::exists(final_dir + "/a.txt"));
  // Refuses to replace without overwrite; replaces with it.
  EXPECT_THROW(rbd::host::StagingDirectory(final_dir, false), std::runtime_error);
  {
    rbd::host::StagingDirectory staging(final_dir, true);
    std::ofstream(staging.file("b.txt")) << "second";
    staging.commit();
  }
  EXPECT_FALSE(fs::exists(final_dir + "/a.txt"));
  EXPECT_TRUE(fs::exists(final_dir + "/b.txt"));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 1);
}

TEST_F(TempDir, AtomicFileWriteReplacesWhole) {
  rbd::host::write_file_atomic(path("f.bin"), "one");
  rbd::host::write_file_atomic(path("f.bin"), "second version");
  std::ifstream in(path("f.bin"));
  std::string s((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(s, "second version");
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 1);
}

}  // namespace
