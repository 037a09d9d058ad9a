#include "distributed.h"

#include <arpa/inet.h>
#include <netdb.h>
#include <sys/socket.h>
#include <unistd.h>

#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <vector>

namespace rbd::trainer {

namespace {

// The local address this machine uses to reach `host`: Gloo binds to it, so
// that ranks on several machines find each other on the right interface
// (a UDP "connect" sends nothing; it only chooses the route).
std::string local_address_towards(const std::string& host, int port) {
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* res = nullptr;
  if (getaddrinfo(host.c_str(), std::to_string(port).c_str(), &hints, &res) != 0 || res == nullptr) {
    throw std::runtime_error("--master " + host + ":" + std::to_string(port) + ": cannot resolve the address");
  }
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  std::string out;
  if (fd >= 0 && connect(fd, res->ai_addr, res->ai_addrlen) == 0) {
    sockaddr_in local{};
    socklen_t len = sizeof local;
    char buf[INET_ADDRSTRLEN] = {0};
    if (getsockname(fd, reinterpret_cast<sockaddr*>(&local), &len) == 0 &&
        inet_ntop(AF_INET, &local.sin_addr, buf, sizeof buf) != nullptr) {
      out = buf;
    }
  }
  if (fd >= 0) close(fd);
  freeaddrinfo(res);
  if (out.empty()) throw std::runtime_error("--master " + host + ": no route to it from this machine");
  return out;
}

std::string seconds_text(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g s", s);
  return buf;
}

int env_int(const char* name, int fallback) {
  const char* v = std::getenv(name);
  if (v == nullptr || *v == '\0') return fallback;
  char* end = nullptr;
  const long x = std::strtol(v, &end, 10);
  if (end == v || *end != '\0') throw std::runtime_error(std::string(name) + "=" + v + ": not an integer");
  return static_cast<int>(x);
}

}  // namespace

struct ProcessGroup::Impl {
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> group;
  std::chrono::milliseconds timeout{0};
};

void group_options_from_environment(GroupOptions* o) {
  o->world_size = env_int("WORLD_SIZE", o->world_size);
  o->rank = env_int("RANK", o->rank);
  if (const char* a = std::getenv("MASTER_ADDR"); a != nullptr && *a != '\0') o->master_addr = a;
  o->master_port = env_int("MASTER_PORT", o->master_port);
}

ProcessGroup::ProcessGroup(const GroupOptions& options) : options_(options) {
  const GroupOptions& o = options_;
  if (o.world_size < 1) throw std::runtime_error("--world-size must be >= 1");
  if (o.rank < 0 || o.rank >= o.world_size) {
    throw std::runtime_error("--rank " + std::to_string(o.rank) + " outside [0, " + std::to_string(o.world_size) + ")");
  }
  if (o.master_port < 1 || o.master_port > 65535) throw std::runtime_error("--master port must be in 1..65535");
  if (!(o.timeout_seconds > 0.0)) throw std::runtime_error("--dist-timeout must be > 0");
  if (o.world_size == 1) return;
  impl_ = std::make_unique<Impl>();
  impl_->timeout = std::chrono::milliseconds(static_cast<std::int64_t>(o.timeout_seconds * 1000.0));
  const std::string where = o.master_addr + ":" + std::to_string(o.master_port);
  try {
    c10d::TCPStoreOptions store_options;
    store_options.port = static_cast<std::uint16_t>(o.master_port);
    store_options.isServer = o.rank == 0;
    store_options.numWorkers = static_cast<std::size_t>(o.world_size);
    store_options.waitWorkers = true;
    store_options.timeout = impl_->timeout;
    impl_->store = c10::make_intrusive<c10d::TCPStore>(o.master_addr, store_options);
    auto group_options = c10d::ProcessGroupGloo::Options::create(impl_->timeout);
    group_options->devices.push_back(
        c10d::ProcessGroupGloo::createDeviceForHostname(local_address_towards(o.master_addr, o.master_port)));
    group_options->threads = 1;
    impl_->group = c10::make_intrusive<c10d::ProcessGroupGloo>(impl_->store, o.rank, o.world_size, group_options);
  } catch (const std::exception& e) {
    throw std::runtime_error("rank " + std::to_string(o.rank) + " of " + std::to_string(o.world_size) +
                             ": rendezvous at " + where + " failed within " + seconds_text(o.timeout_seconds) +
                             " (are all ranks started, with the same --master and --world-size?): " +
                             std::string(e.what()).substr(0, 300));
  }
}

ProcessGroup::~ProcessGroup() = default;

void ProcessGroup::all_reduce_sum(torch::Tensor& t) {
  if (!distributed()) return;
  std::vector<torch::Tensor> tensors{t};
  try {
    impl_->group->allreduce(tensors)->wait(impl_->timeout);
  } catch (const std::exception& e) {
    throw std::runtime_error("rank " + std::to_string(rank()) + " of " + std::to_string(world_size()) +
                             ": all-reduce failed: another rank stopped or did not answer within " +
                             seconds_text(options_.timeout_seconds) + ": " + std::string(e.what()).substr(0, 300));
  }
}

void ProcessGroup::broadcast(torch::Tensor& t, int root) {
  if (!distributed()) return;
  std::vector<torch::Tensor> tensors{t};
  c10d::BroadcastOptions bo;
  bo.rootRank = root;
  try {
    impl_->group->broadcast(tensors, bo)->wait(impl_->timeout);
  } catch (const std::exception& e) {
    throw std::runtime_error("rank " + std::to_string(rank()) + " of " + std::to_string(world_size()) +
                             ": broadcast failed: another rank stopped or did not answer within " +
                             seconds_text(options_.timeout_seconds) + ": " + std::string(e.what()).substr(0, 300));
  }
}

}  // namespace rbd::trainer
