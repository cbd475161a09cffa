#pragma once
// Multi-process data-parallel training (issue 8): every process holds the whole model, takes its
// own slice of each global batch, and averages gradients with an allreduce of LibTorch's c10d
// process group (Gloo on the CPU, NCCL for CUDA when LibTorch was built with it). Rendezvous by a
// c10d::TCPStore at MASTER_ADDR:MASTER_PORT, hosted by rank 0.
#include <torch/torch.h>

#include <memory>
#include <string>
#include <vector>

namespace gh::model {

// Who this process is. Read from the torchrun variables (RANK, WORLD_SIZE, LOCAL_RANK) or, when
// those are absent, from Slurm's (SLURM_PROCID, SLURM_NTASKS, SLURM_LOCALID); MASTER_ADDR and
// MASTER_PORT name the rendezvous (defaults 127.0.0.1 and 29500).
struct DistributedEnv {
  int rank = 0;                           // this process, 0 .. world_size - 1
  int world_size = 1;                     // processes in the job (1 = no process group)
  int local_rank = 0;                     // this process on its node (its CUDA device)
  std::string master_addr = "127.0.0.1";  // host of the TCPStore (rank 0's node)
  int master_port = 29500;                // TCP port of the TCPStore
  double timeout_s = 1800.0;              // seconds a collective or the rendezvous may wait
};

// The environment's process layout (InputError-free: malformed numbers throw OptionError naming
// the variable).
DistributedEnv DistributedEnvFromEnvironment();

// A process group for averaging gradients. With world_size 1 every call is a no-op.
class DataParallel {
 public:
  DataParallel(const DistributedEnv& env, const torch::Device& device);
  ~DataParallel();
  DataParallel(const DataParallel&) = delete;
  DataParallel& operator=(const DataParallel&) = delete;

  int rank() const { return env_.rank; }
  int world_size() const { return env_.world_size; }
  bool is_main() const { return env_.rank == 0; }
  bool active() const { return env_.world_size > 1; }

  // Replaces each tensor by the mean over the processes (one flat buffer, one allreduce).
  void AverageTensors(const std::vector<torch::Tensor>& tensors);
  // Averages the gradients of `params` (undefined gradients count as zeros).
  void AverageGradients(const std::vector<torch::Tensor>& params);
  // Copies rank 0's values of `tensors` to every process.
  void Broadcast(const std::vector<torch::Tensor>& tensors);
  // Waits for every process.
  void Barrier();

 private:
  struct Impl;
  DistributedEnv env_;
  std::unique_ptr<Impl> impl_;
};

// Parameters and floating buffers of a module: what every process starts from (rank 0's values).
std::vector<torch::Tensor> FloatingTensors(torch::nn::Module& module);
// Buffers that training changes: the mappings' w_avg trackers. Each is a lerp of its batch's mean
// w, so the mean over processes of the per-process trackers is the global batch's tracker.
std::vector<torch::Tensor> Trackers(torch::nn::Module& module);
// Whether any process got a stop signal (one allreduce of a flag per step when data parallel).
bool AnyProcessStopping(DataParallel& dp);

}  // namespace gh::model
