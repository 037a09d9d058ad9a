// Data-parallel training over LibTorch's c10d (Gloo on loopback), with real
// rbd-train processes: two ranks hold bitwise the same model after every
// step and end where one process with the combined batch ends; --resume
// works for the group; a rank that is killed makes the other exit non-zero
// within the timeout; a rank alone fails the rendezvous with a clear error.
#include <gtest/gtest.h>
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "train.h"
#include "trainer_test_data.h"

namespace {
namespace fs = std::filesystem;
namespace tr = rbd::trainer;
using Clock = std::chrono::steady_clock;

// A TCP port that is free on loopback now.
int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t len = sizeof a;
  if (fd < 0 || ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
    throw std::runtime_error("no free port");
  }
  ::close(fd);
  return ntohs(a.sin_port);
}

// rbd-train with `args`, stdout and stderr to `log`.
pid_t spawn(const std::vector<std::string>& args, const std::string& log) {
  std::vector<std::string> all = {RBD_TRAIN_EXE};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  const pid_t pid = ::fork();
  if (pid == 0) {
    const int fd = ::open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 1);
    ::dup2(fd, 2);
    ::execv(argv[0], argv.data());
    ::_exit(127);
  }
  return pid;
}

// Exit code of `pid` (128 + signal if killed), or -1 after `limit`.
int wait_for(pid_t pid, std::chrono::seconds limit) {
  const auto deadline = Clock::now() + limit;
  int status = 0;
  while (Clock::now() < deadline) {
    const pid_t r = ::waitpid(pid, &status, WNOHANG);
    if (r == pid) return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ::kill(pid, SIGKILL);
  ::waitpid(pid, &status, 0);
  return -1;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::vector<std::string> lines(const std::string& path) {
  std::vector<std::string> out;
  std::ifstream in(path);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

bool is_buffer(const std::string& name) {
  return name.find("running_") != std::string::npos || name.find("num_batches_tracked") != std::string::npos;
}

class Distributed : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = (fs::temp_directory_path() / ("rbd_dist_" + std::to_string(::getpid()) + "_" +
                                          ::testing::UnitTest::GetInstance()->current_test_info()->name()))
                .string();
    fs::remove_all(root_);
    fs::create_directories(root_);
    rbd_test::TinyDataset spec;
    spec.n = 10;
    spec.steps = 9;
    data_ = root_ + "/data";
    rbd_test::write_tiny_dataset(data_, spec);
  }
  void TearDown() override { fs::remove_all(root_); }

  // The common options of every run here: 7 training trajectories x 7 windows.
  std::vector<std::string> args(const std::string& out, int epochs) const {
    return {"--data", data_, "--out", out, "--model", "so3", "--epochs", std::to_string(epochs), "--seq-len", "4",
            "--threads", "1", "--seed", "0", "--quiet"};
  }
  std::vector<std::string> rank_args(const std::string& out, int epochs, int rank, int port, int batch,
                                     int timeout_seconds = 20) const {
    std::vector<std::string> a = args(out, epochs);
    for (const std::string& s : {std::string("--batch"), std::to_string(batch), std::string("--world-size"),
                                 std::string("2"), std::string("--rank"), std::to_string(rank),
                                 std::string("--master"), "127.0.0.1:" + std::to_string(port),
                                 std::string("--dist-timeout"), std::to_string(timeout_seconds), std::string("--step-log"),
                                 root_ + "/steps" + std::to_string(rank)}) {
      a.push_back(s);
    }
    return a;
  }
  // Two ranks of one group; both must succeed.
  void run_group(const std::string& out0, const std::string& out1, int epochs, bool resume = false) {
    const int port = free_port();
    auto a0 = rank_args(out0, epochs, 0, port, 3), a1 = rank_args(out1, epochs, 1, port, 3);
    if (resume) {
      a0.push_back("--resume");
      a1.push_back("--resume");
    }
    const pid_t r0 = spawn(a0, root_ + "/rank0.log");
    const pid_t r1 = spawn(a1, root_ + "/rank1.log");
    const int c1 = wait_for(r1, std::chrono::seconds(180));
    const int c0 = wait_for(r0, std::chrono::seconds(180));
    ASSERT_EQ(c0, 0) << slurp(root_ + "/rank0.log");
    ASSERT_EQ(c1, 0) << slurp(root_ + "/rank1.log");
  }
  std::string root_, data_;
};

TEST_F(Distributed, TwoRanksStayIdenticalAndMatchOneProcessWithTheCombinedBatch) {
  // Ranks with their own --out: rank 1 must write nothing there.
  run_group(root_ + "/group", root_ + "/rank1_out", 2);
  EXPECT_FALSE(fs::exists(root_ + "/rank1_out")) << "rank 1 wrote a run directory";
  const auto steps0 = lines(root_ + "/steps0"), steps1 = lines(root_ + "/steps1");
  // 7 training trajectories x 7 windows = 49, global batch 2 x 3 = 6: 9 steps
  // per epoch, the last with 1 window, so that rank 1 has none in it.
  ASSERT_EQ(steps0.size(), 18u);
  ASSERT_EQ(steps1.size(), steps0.size());
  for (std::size_t i = 0; i < steps0.size(); ++i) {
    EXPECT_EQ(steps0[i], steps1[i]) << "the ranks' models differ after step " << i + 1;
  }

  // One process, batch 6 in two micro-batches of 3 (BatchNorm statistics per
  // 3 windows, as on each rank): the same parameters to float tolerance.
  tr::TrainOptions o;
  o.data_dir = data_;
  o.out_dir = root_ + "/single";
  o.epochs = 2;
  o.seq_len = 4;
  o.threads = 1;
  o.batch = 6;
  o.micro_batches = 2;
  o.progress = false;
  tr::run_training(o);
  const auto group = tr::read_checkpoint_tensors(root_ + "/group/checkpoint_last.pt");
  const auto single = tr::read_checkpoint_tensors(o.out_dir + "/checkpoint_last.pt");
  ASSERT_EQ(group.size(), single.size());
  double worst = 0.0;
  std::size_t compared = 0;
  for (const auto& [name, g] : group) {
    if (is_buffer(name)) continue;  // running statistics: rank 0's share only (docs/scale-out.md)
    const auto& s = single.at(name);
    ASSERT_EQ(g.size(), s.size()) << name;
    for (std::size_t i = 0; i < g.size(); ++i) {
      const double d = std::abs(static_cast<double>(g[i]) - static_cast<double>(s[i]));
      worst = std::max(worst, d / (1.0 + std::abs(static_cast<double>(s[i]))));
      ++compared;
    }
  }
  std::printf("2 ranks vs 1 process with the combined batch, 18 steps: %zu parameters, max relative difference %.3g\n",
              compared, worst);
  EXPECT_GT(compared, 1000u);
  EXPECT_LT(worst, 1e-4);
}

TEST_F(Distributed, GroupResumesExactly) {
  run_group(root_ + "/straight", root_ + "/straight", 2);
  const auto reference = tr::read_checkpoint_tensors(root_ + "/straight/checkpoint_last.pt");
  run_group(root_ + "/resumed", root_ + "/resumed", 1);
  run_group(root_ + "/resumed", root_ + "/resumed", 2, /*resume=*/true);
  const auto after = tr::read_checkpoint_tensors(root_ + "/resumed/checkpoint_last.pt");
  ASSERT_EQ(after.size(), reference.size());
  for (const auto& [name, values] : reference) EXPECT_EQ(values, after.at(name)) << name;
}

// Rank 1 is killed (its connections close) or stopped (SIGSTOP: it holds
// its connections but never answers): rank 0 must exit non-zero, at once in
// the first case and within --dist-timeout (5 s) plus a margin in the second.
void stop_rank_1_and_time_rank_0(const std::string& root, const std::vector<std::string>& a0,
                                 const std::vector<std::string>& a1, int signal, const char* what) {
  const pid_t r0 = spawn(a0, root + "/rank0.log");
  const pid_t r1 = spawn(a1, root + "/rank1.log");
  const auto deadline = Clock::now() + std::chrono::seconds(120);
  while (lines(root + "/steps0").size() < 3 && Clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_GE(lines(root + "/steps0").size(), 3u) << slurp(root + "/rank0.log");
  ::kill(r1, signal);
  const auto stopped = Clock::now();
  const int code = wait_for(r0, std::chrono::seconds(60));
  const double seconds = std::chrono::duration<double>(Clock::now() - stopped).count();
  ::kill(r1, SIGKILL);
  ::waitpid(r1, nullptr, 0);
  const std::string log = slurp(root + "/rank0.log");
  std::printf("rank 1 %s: rank 0 exited with %d after %.1f s (--dist-timeout 5)\n", what, code, seconds);
  EXPECT_NE(code, -1) << "rank 0 hung for 60 s";
  EXPECT_NE(code, 0);
  EXPECT_LT(seconds, 5.0 + 10.0);
  EXPECT_NE(log.find("rank 0 of 2"), std::string::npos) << log;
}

TEST_F(Distributed, KilledRankMakesTheOtherExitAtOnce) {
  const int port = free_port();
  stop_rank_1_and_time_rank_0(root_, rank_args(root_ + "/run", 1000, 0, port, 3, 5),
                              rank_args(root_ + "/run", 1000, 1, port, 3, 5), SIGKILL, "killed");
}

TEST_F(Distributed, StoppedRankMakesTheOtherExitWithinTheTimeout) {
  const int port = free_port();
  stop_rank_1_and_time_rank_0(root_, rank_args(root_ + "/run", 1000, 0, port, 3, 5),
                              rank_args(root_ + "/run", 1000, 1, port, 3, 5), SIGSTOP, "stopped");
}

TEST_F(Distributed, RankAloneFailsTheRendezvousClearly) {
  tr::TrainOptions o;
  o.data_dir = data_;
  o.out_dir = root_ + "/alone";
  o.threads = 1;
  o.progress = false;
  o.world_size = 2;
  o.rank = 0;
  o.master_port = free_port();
  o.dist_timeout_seconds = 2.0;
  const auto start = Clock::now();
  try {
    tr::run_training(o);
    FAIL() << "a group of one rank out of two trained";
  } catch (const std::runtime_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("rendezvous at 127.0.0.1:" + std::to_string(o.master_port)), std::string::npos) << what;
  }
  EXPECT_LT(std::chrono::duration<double>(Clock::now() - start).count(), 30.0);
  o.rank = 2;
  EXPECT_THROW(tr::run_training(o), std::runtime_error);
}

}  // namespace
