#include "model/distributed.h"

#include <torch/version.h>

#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#ifdef USE_C10D_NCCL
#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>
#endif

#include <chrono>
#include <cstdlib>

#include "base/error.h"
#include "base/stop_signal.h"

namespace gh::model {

namespace {

// The tensors as one flat buffer of `dtype` (one collective for all of them).
std::vector<torch::Tensor> FlatBuffer(const std::vector<torch::Tensor>& tensors,
                                      torch::ScalarType dtype) {
  std::vector<torch::Tensor> flat_parts;
  for (const auto& t : tensors) flat_parts.push_back(t.reshape({-1}).to(dtype));
  return {torch::cat(flat_parts).contiguous()};
}

// Copies the flat buffer back into the tensors it was made of.
void Unflatten(const torch::Tensor& buffer, const std::vector<torch::Tensor>& tensors) {
  int64_t offset = 0;
  for (const auto& t : tensors) {
    const int64_t n = t.numel();
    t.copy_(buffer.narrow(0, offset, n).view(t.sizes()));
    offset += n;
  }
}

// An integer environment variable, or `fallback` when unset.
int EnvInt(const char* name, int fallback) {
  const char* text = std::getenv(name);
  if (!text || !*text) return fallback;
  char* end = nullptr;
  const long v = std::strtol(text, &end, 10);
  if (*end != '\0') {
    throw OptionError(name, std::string("environment variable is not an integer: '") + text + "'");
  }
  return static_cast<int>(v);
}

bool EnvSet(const char* name) {
  const char* text = std::getenv(name);
  return text && *text;
}

}  // namespace

DistributedEnv DistributedEnvFromEnvironment() {
  DistributedEnv env;
  if (EnvSet("WORLD_SIZE")) {  // torchrun and friends
    env.world_size = EnvInt("WORLD_SIZE", 1);
    env.rank = EnvInt("RANK", 0);
    env.local_rank = EnvInt("LOCAL_RANK", 0);
  } else if (EnvSet("SLURM_NTASKS")) {  // srun
    env.world_size = EnvInt("SLURM_NTASKS", 1);
    env.rank = EnvInt("SLURM_PROCID", 0);
    env.local_rank = EnvInt("SLURM_LOCALID", 0);
  }
  if (EnvSet("MASTER_ADDR")) env.master_addr = std::getenv("MASTER_ADDR");
  env.master_port = EnvInt("MASTER_PORT", env.master_port);
  GH_CHECK_OPTION(env.world_size >= 1, "WORLD_SIZE", "must be at least 1");
  GH_CHECK_OPTION(env.rank >= 0 && env.rank < env.world_size, "RANK",
                  "must lie in [0, WORLD_SIZE) (got " + std::to_string(env.rank) + " of " +
                      std::to_string(env.world_size) + ")");
  GH_CHECK_OPTION(env.master_port > 0 && env.master_port < 65536, "MASTER_PORT",
                  "must be a TCP port");
  return env;
}

// LibTorch 2 made the Gloo and NCCL groups backends of a ProcessGroup (c10d::Backend), with the
// same allreduce / broadcast / barrier; 1.13's derive from ProcessGroup itself.
#if TORCH_VERSION_MAJOR >= 2
using GroupBackend = c10d::Backend;
#else
using GroupBackend = c10d::ProcessGroup;
#endif

struct DataParallel::Impl {
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<GroupBackend> group;
};

DataParallel::DataParallel(const DistributedEnv& env, const torch::Device& device) : env_(env) {
  GH_CHECK_OPTION(env.world_size >= 1 && env.rank >= 0 && env.rank < env.world_size, "RANK",
                  "must lie in [0, WORLD_SIZE)");
  if (env.world_size == 1) return;
  impl_ = std::make_unique<Impl>();
  const auto timeout = std::chrono::milliseconds(static_cast<int64_t>(env.timeout_s * 1000.0));
  c10d::TCPStoreOptions store_options;
  store_options.port = static_cast<uint16_t>(env.master_port);
  store_options.isServer = env.rank == 0;
  store_options.numWorkers = static_cast<size_t>(env.world_size);
  store_options.waitWorkers = true;
  store_options.timeout = timeout;
  try {
    impl_->store = c10::make_intrusive<c10d::TCPStore>(env.master_addr, store_options);
    if (device.is_cuda()) {
#ifdef USE_C10D_NCCL
      auto options = c10d::ProcessGroupNCCL::Options::create();
      options->timeout = timeout;
      impl_->group = c10::make_intrusive<c10d::ProcessGroupNCCL>(impl_->store, env.rank,
                                                                 env.world_size, options);
#else
      throw OptionError("device", "cuda data parallelism needs a LibTorch built with NCCL");
#endif
    } else {
      auto options = c10d::ProcessGroupGloo::Options::create(timeout);
      // On one machine the loopback interface; across nodes the interface of this host's name.
      const bool local = env.master_addr == "127.0.0.1" || env.master_addr == "localhost";
      options->devices.push_back(local
                                     ? c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1")
                                     : c10d::ProcessGroupGloo::createDefaultDevice());
      impl_->group = c10::make_intrusive<c10d::ProcessGroupGloo>(impl_->store, env.rank,
                                                                 env.world_size, options);
    }
  } catch (const OptionError&) {
    throw;
  } catch (const std::exception& e) {
    throw Error("data parallel rendezvous at " + env.master_addr + ":" +
                std::to_string(env.master_port) + " (rank " + std::to_string(env.rank) + " of " +
                std::to_string(env.world_size) + ") failed: " + e.what());
  }
}

DataParallel::~DataParallel() = default;

void DataParallel::AverageTensors(const std::vector<torch::Tensor>& tensors) {
  if (!active() || tensors.empty()) return;
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> buffer = FlatBuffer(tensors, torch::kFloat);
  impl_->group->allreduce(buffer)->wait();
  buffer[0].div_(static_cast<double>(env_.world_size));
  Unflatten(buffer[0], tensors);
}

void DataParallel::AverageGradients(const std::vector<torch::Tensor>& params) {
  if (!active()) return;
  std::vector<torch::Tensor> grads;
  for (const auto& p : params) {
    if (!p.requires_grad()) continue;
    if (!p.grad().defined()) p.mutable_grad() = torch::zeros_like(p);
    grads.push_back(p.grad());
  }
  AverageTensors(grads);
}

void DataParallel::Broadcast(const std::vector<torch::Tensor>& tensors) {
  if (!active() || tensors.empty()) return;
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> buffer = FlatBuffer(tensors, torch::kDouble);
  impl_->group->broadcast(buffer)->wait();
  Unflatten(buffer[0], tensors);
}

void DataParallel::Barrier() {
  if (!active()) return;
  impl_->group->barrier()->wait();
}

std::vector<torch::Tensor> FloatingTensors(torch::nn::Module& m) {
  std::vector<torch::Tensor> v;
  for (auto& p : m.parameters()) v.push_back(p);
  for (auto& b : m.buffers()) {
    if (b.is_floating_point()) v.push_back(b);
  }
  return v;
}

std::vector<torch::Tensor> Trackers(torch::nn::Module& m) {
  std::vector<torch::Tensor> v;
  for (auto& b : m.named_buffers()) {
    if (b.key().find("w_avg") != std::string::npos) v.push_back(b.value());
  }
  return v;
}

bool AnyProcessStopping(DataParallel& dp) {
  if (!dp.active()) return StopSignal() != 0;
  std::vector<torch::Tensor> flag = {torch::full({1}, StopSignal() != 0 ? 1.0 : 0.0)};
  dp.AverageTensors(flag);
  return flag[0].item<double>() > 0.0;
}

}  // namespace gh::model
