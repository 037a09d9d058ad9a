// Data-parallel training across processes and machines on LibTorch's c10d:
// a TCPStore rendezvous at the master's address and a Gloo process group
// (docs/scale-out.md). LibTorch types in the interface: only train.cpp and
// the tests include it.
#pragma once

#include <torch/torch.h>

#include <chrono>
#include <cstdint>
#include <memory>
#include <string>

#include "train.h"  // GroupOptions

namespace rbd::trainer {

// A process group of world_size ranks. With world_size 1 it is a no-op
// group: every collective returns at once with the input unchanged.
class ProcessGroup {
 public:
  // Joins the group: rank 0 serves the store at master_addr:master_port,
  // the others connect to it; returns when all ranks are there. Throws
  // std::runtime_error (with the address and the timeout) when they are
  // not within timeout_seconds.
  explicit ProcessGroup(const GroupOptions& options);
  ~ProcessGroup();
  ProcessGroup(const ProcessGroup&) = delete;
  ProcessGroup& operator=(const ProcessGroup&) = delete;

  int rank() const { return options_.rank; }
  int world_size() const { return options_.world_size; }
  bool distributed() const { return options_.world_size > 1; }

  // In place, on a contiguous CPU tensor. Throws std::runtime_error naming
  // this rank when another rank has stopped or does not answer within the
  // timeout, so that no rank hangs.
  void all_reduce_sum(torch::Tensor& t);
  void broadcast(torch::Tensor& t, int root);

 private:
  struct Impl;
  GroupOptions options_;
  std::unique_ptr<Impl> impl_;
};

}  // namespace rbd::trainer
