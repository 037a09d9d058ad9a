// A temporary folder per test for the trainer's tests that train runs, and
// the options of a quiet one-thread run in it (bitwise reproducible and
// friendly to parallel ctest).
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>
#include <utility>

#include "train.h"

namespace rbd_test {

class TrainerRunTest : public ::testing::Test {
 protected:
  explicit TrainerRunTest(std::string prefix) : prefix_(std::move(prefix)) {}
  void SetUp() override {
    namespace fs = std::filesystem;
    root_ = (fs::temp_directory_path() / (prefix_ + std::to_string(::getpid()) + "_" +
                                          ::testing::UnitTest::GetInstance()->current_test_info()->name()))
                .string();
    fs::remove_all(root_);
    fs::create_directories(root_);
  }
  void TearDown() override { std::filesystem::remove_all(root_); }

  rbd::trainer::TrainOptions options(const std::string& data, const std::string& run) const {
    rbd::trainer::TrainOptions o;
    o.data_dir = data;
    o.out_dir = run;
    o.threads = 1;
    o.progress = false;
    return o;
  }

  std::string root_;

 private:
  std::string prefix_;
};

}  // namespace rbd_test
