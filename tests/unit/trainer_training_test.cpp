// End-to-end training on a tiny dataset written by the test itself: the
// loss falls by a large factor, --resume continues exactly (also after
// SIGKILL), a diverging run stops and keeps its last good checkpoint,
// evaluation runs and reports, and bad run directories or options are refused
// clearly.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "eval.h"
#include "train.h"
#include "trainer_run_fixture.h"
#include "trainer_test_data.h"

namespace {
namespace fs = std::filesystem;
namespace tr = rbd::trainer;

class TinyRuns : public rbd_test::TrainerRunTest {
 protected:
  TinyRuns() : TrainerRunTest("rbd_trainer_runs_") {}
};

TEST_F(TinyRuns, So3OverfitsTinyDatasetAndEvaluates) {
  rbd_test::TinyDataset spec;  // 8 trajectories of 16 frames
  const std::string data = root_ + "/data";
  rbd_test::write_tiny_dataset(data, spec);
  tr::TrainOptions o = options(data, root_ + "/run");
  o.epochs = 20;
  o.batch = 8;
  o.seq_len = 6;
  o.lr = 3e-3;
  const auto start = std::chrono::steady_clock::now();
  const tr::TrainSummary s = tr::run_training(o);
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  ASSERT_EQ(s.epochs_done, 20);
  ASSERT_EQ(s.train.size(), 20u);
  const double first = s.train.front().total, last = s.train.back().total;
  std::printf("so3 overfit: train loss %.5g -> %.5g (factor %.1f), dyn %.4g -> %.4g, %.1f windows/s, %.1f s\n", first,
              last, first / last, s.train.front().dyn, s.train.back().dyn, s.windows_per_second, seconds);
  EXPECT_GT(first / last, 10.0) << "the training loss should fall by more than 10x on 5 training trajectories";
  EXPECT_LT(s.train.back().dyn, 0.5 * s.train.front().dyn);
  EXPECT_GT(s.windows_per_second, 0.0);

  // Run directory contents.
  for (const char* f : {"config.json", "split.json", "checkpoint_last.pt", "checkpoint_best.pt", "metrics.jsonl"}) {
    EXPECT_TRUE(fs::exists(o.out_dir + "/" + f)) << f;
  }
  std::ifstream metrics(o.out_dir + "/metrics.jsonl");
  std::string line;
  int lines = 0;
  while (std::getline(metrics, line)) {
    const auto j = nlohmann::json::parse(line);
    EXPECT_EQ(j.at("epoch").get<int>(), ++lines);
    EXPECT_GT(j.at("windows_per_s").get<double>(), 0.0);
    EXPECT_EQ(j.at("J_principal_moments").size(), 3u);
  }
  EXPECT_EQ(lines, 20);

  // Evaluation on the test split.
  tr::EvalOptions e;
  e.run_dir = o.out_dir;
  e.split = "test";
  e.horizon = 10;
  e.threads = 1;
  e.json_path = root_ + "/report.json";
  const tr::EvalReport r = tr::run_evaluation(e);
  EXPECT_EQ(r.trajectories, 2);
  EXPECT_TRUE(r.refused.empty()) << "no rate the runtime refuses on the overfitted run";
  EXPECT_EQ(r.per_step_mean_x1e3.size(), 10u);
  EXPECT_TRUE(std::isfinite(r.pixel_mse_x1e3_mean));
  EXPECT_TRUE(r.has_inertia);
  std::ifstream in(e.json_path);
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("split"), "test");
  EXPECT_EQ(j.at("horizon"), 10);
  EXPECT_TRUE(j.at("trajectories_refused").is_array());
  EXPECT_TRUE(j.at("pixel_mse_x1e3").contains("mean"));
  EXPECT_TRUE(j.at("pixel_mse_x1e3").contains("std"));
  EXPECT_EQ(j.at("principal_moments").at("true"), (std::vector<double>{1.0 / 3.0, 2.0 / 3.0, 1.0}));
  EXPECT_EQ(j.at("principal_moments").at("learned").size(), 3u);
  EXPECT_TRUE(j.at("principal_moments").contains("max_rel_error"));
  for (const char* f : {"per_step.csv", "per_step_mse.png", "strip.png", "report.json"}) {
    EXPECT_TRUE(fs::exists(r.out_dir + "/" + f)) << f;
  }
  // A horizon longer than the trajectories is refused.
  e.horizon = 15;
  EXPECT_THROW(tr::run_evaluation(e), std::runtime_error);
}

TEST_F(TinyRuns, ResumeGivesTheSameParametersAsAnUninterruptedRun) {
  rbd_test::TinyDataset spec;
  spec.n = 6;
  spec.steps = 7;
  const std::string data = root_ + "/data";
  rbd_test::write_tiny_dataset(data, spec);
  for (const std::string model : {"so3", "lstm"}) {
    tr::TrainOptions o = options(data, root_ + "/straight-" + model);
    o.model = model;
    o.epochs = 2;
    o.batch = 4;
    o.seq_len = 4;
    tr::run_training(o);

    tr::TrainOptions first = options(data, root_ + "/resumed-" + model);
    first.model = model;
    first.epochs = 1;
    first.batch = 4;
    first.seq_len = 4;
    tr::run_training(first);
    const auto after_one = tr::read_checkpoint_tensors(first.out_dir + "/checkpoint_last.pt");
    tr::TrainOptions second = first;
    second.epochs = 2;
    second.resume = true;
    const tr::TrainSummary s = tr::run_training(second);
    EXPECT_EQ(s.epochs_done, 2);
    EXPECT_EQ(s.train.size(), 1u);  // only epoch 2 ran in the resumed call

    const auto a = tr::read_checkpoint_tensors(o.out_dir + "/checkpoint_last.pt");
    const auto b = tr::read_checkpoint_tensors(second.out_dir + "/checkpoint_last.pt");
    ASSERT_EQ(a.size(), b.size());
    bool changed = false;
    for (const auto& [name, values] : a) {
      ASSERT_TRUE(b.count(name)) << name;
      EXPECT_EQ(values, b.at(name)) << model << ": " << name << " differs after resume";
      if (after_one.at(name) != values) changed = true;
    }
    EXPECT_TRUE(changed) << "epoch 2 changed nothing, so the comparison proves nothing";
    if (model == "so3") {
      // Stopped by --max-minutes inside epoch 1 (after its first batch), then resumed.
      tr::TrainOptions cut = options(data, root_ + "/cut-" + model);
      cut.model = model;
      cut.epochs = 2;
      cut.batch = 4;
      cut.seq_len = 4;
      cut.max_minutes = 1e-9;
      const tr::TrainSummary c = tr::run_training(cut);
      EXPECT_TRUE(c.stopped_by_time);
      EXPECT_EQ(c.epochs_done, 0);
      cut.max_minutes = 0.0;
      cut.resume = true;
      EXPECT_EQ(tr::run_training(cut).epochs_done, 2);
      const auto d = tr::read_checkpoint_tensors(cut.out_dir + "/checkpoint_last.pt");
      for (const auto& [name, values] : a) EXPECT_EQ(values, d.at(name)) << "mid-epoch resume: " << name << " differs";
    }
    // The resumed run's metrics hold both epochs once.
    std::ifstream in(second.out_dir + "/metrics.jsonl");
    std::string line;
    int lines = 0;
    while (std::getline(in, line)) ++lines;
    EXPECT_EQ(lines, 2);
  }
}

TEST_F(TinyRuns, RefusesToOverwriteAndChecksResumedOptions) {
  rbd_test::TinyDataset spec;
  spec.n = 4;
  spec.steps = 4;
  const std::string data = root_ + "/data";
  rbd_test::write_tiny_dataset(data, spec);
  tr::TrainOptions o = options(data, root_ + "/run");
  o.epochs = 1;
  o.batch = 4;
  o.seq_len = 3;
  o.model = "node";
  tr::run_training(o);
  try {
    tr::run_training(o);
    FAIL() << "an existing run was overwritten";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("--resume"), std::string::npos) << e.what();
  }
  tr::TrainOptions changed = o;
  changed.resume = true;
  changed.lr = 5e-4;
  try {
    tr::run_training(changed);
    FAIL() << "resumed with a different learning rate";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("lr"), std::string::npos) << e.what();
  }
  tr::TrainOptions latent = options(data, root_ + "/latent");
  latent.model = "lstm";
  latent.loss_preset = "all";
  EXPECT_THROW(tr::run_training(latent), std::runtime_error);
  tr::TrainOptions cuda = options(data, root_ + "/cuda");
  cuda.device = "gpu";
  EXPECT_THROW(tr::run_training(cuda), std::runtime_error);
}

}  // namespace

namespace {

// Nanoseconds of the last modification, or -1 if the file does not exist.
long long mtime_ns(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return -1;
  return static_cast<long long>(st.st_mtim.tv_sec) * 1000000000LL + st.st_mtim.tv_nsec;
}

}  // namespace

// The rbd-train process is killed with SIGKILL in the middle of an epoch,
// after it has rewritten checkpoint_last.pt a few times (--checkpoint-minutes 0:
// after every batch; the kill may land while a checkpoint is being written).
// --resume then ends with bitwise the parameters of a run never interrupted.
TEST_F(TinyRuns, SigkillMidEpochThenResumeLosesNothing) {
  rbd_test::TinyDataset spec;
  spec.n = 8;
  spec.steps = 7;
  const std::string data = root_ + "/data";
  rbd_test::write_tiny_dataset(data, spec);
  tr::TrainOptions o = options(data, root_ + "/straight");
  o.epochs = 2;
  o.batch = 2;
  o.seq_len = 4;
  tr::run_training(o);
  const auto reference = tr::read_checkpoint_tensors(o.out_dir + "/checkpoint_last.pt");

  const std::string run = root_ + "/killed";
  const std::string checkpoint = run + "/checkpoint_last.pt";
  std::vector<std::string> args = {RBD_TRAIN_EXE, "--data", data, "--out", run, "--model", "so3",
                                   "--epochs", "2", "--batch", "2", "--seq-len", "4", "--threads", "1",
                                   "--seed", "0", "--checkpoint-minutes", "0", "--quiet"};
  std::vector<char*> argv;
  for (auto& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t child = ::fork();
  ASSERT_GE(child, 0);
  if (child == 0) {
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  // Wait until the checkpoint has been written three times, then kill.
  int writes = 0;
  long long last = -1;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (writes < 3 && std::chrono::steady_clock::now() < deadline) {
    const long long t = mtime_ns(checkpoint);
    if (t != last && t >= 0) {
      ++writes;
      last = t;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  ::kill(child, SIGKILL);
  int status = 0;
  ASSERT_EQ(::waitpid(child, &status, 0), child);
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL)
      << "rbd-train ended before it was killed (exit status " << status << "): the test proves nothing";
  ASSERT_GE(writes, 3) << "no checkpoint within 120 s";
  // Killed before the end: fewer than 2 epochs in the metrics.
  int epochs_logged = 0;
  {
    std::ifstream in(run + "/metrics.jsonl");
    std::string line;
    while (std::getline(in, line)) ++epochs_logged;
  }
  EXPECT_LT(epochs_logged, 2);

  tr::TrainOptions resumed = options(data, run);
  resumed.epochs = 2;
  resumed.batch = 2;
  resumed.seq_len = 4;
  resumed.resume = true;
  const tr::TrainSummary s = tr::run_training(resumed);
  EXPECT_EQ(s.epochs_done, 2);
  const auto after = tr::read_checkpoint_tensors(checkpoint);
  ASSERT_EQ(after.size(), reference.size());
  for (const auto& [name, values] : reference) {
    ASSERT_TRUE(after.count(name)) << name;
    EXPECT_EQ(values, after.at(name)) << name << " differs after SIGKILL + --resume";
  }
  std::printf("killed after %d checkpoint writes, %d epochs logged; resumed to bitwise the same parameters\n",
              writes, epochs_logged);
}

// An absurd learning rate makes every loss after the first step infinite or
// NaN: the run stops after --max-bad-batches of them with an error that says
// so, and the checkpoint on disk is the last good (finite) state.
TEST_F(TinyRuns, DivergingRunStopsAndKeepsTheLastGoodCheckpoint) {
  rbd_test::TinyDataset spec;
  spec.n = 8;
  spec.steps = 7;
  const std::string data = root_ + "/data";
  rbd_test::write_tiny_dataset(data, spec);
  tr::TrainOptions o = options(data, root_ + "/run");
  o.epochs = 2;
  o.batch = 2;
  o.seq_len = 4;
  o.lr = 1e30;
  o.checkpoint_minutes = 0.0;
  o.max_bad_batches = 3;
  try {
    tr::run_training(o);
    FAIL() << "a diverged run did not stop";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("not finite in 3 consecutive batches"), std::string::npos) << what;
    EXPECT_NE(what.find("checkpoint_last.pt holds the last good state"), std::string::npos) << what;
  }
  const auto tensors = tr::read_checkpoint_tensors(o.out_dir + "/checkpoint_last.pt");
  ASSERT_FALSE(tensors.empty());
  for (const auto& [name, values] : tensors) {
    for (float v : values) ASSERT_TRUE(std::isfinite(v)) << name << " in the kept checkpoint is not finite";
  }
}
