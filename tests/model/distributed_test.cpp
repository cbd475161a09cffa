// Data-parallel training: two processes on localhost (Gloo, TCPStore rendezvous) end with the
// parameters of one process training on the same global batches; the environment is read the
// torchrun and the Slurm way.
#include "model/distributed.h"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <optional>

#include "base/error.h"
#include "base/log.h"
#include "fixture.h"
#include "model/train.h"
#include "test_util.h"

extern char** environ;

namespace gh::model {
namespace {

constexpr const char* kWorkerVariable = "GH_TEST_DP_WORKER_OPTIONS";

// A child process of the two-process test: runs before main (so before gtest and before any torch
// thread pool exists), trains its share and exits.
bool RunWorkerIfAsked() {
  const char* options_path = std::getenv(kWorkerVariable);
  if (!options_path) return false;
  int code = 0;
  try {
    SetQuiet(true);
    Train(ReadJson(options_path).get<TrainOptions>(), DistributedEnvFromEnvironment());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "data-parallel worker failed: %s\n", e.what());
    code = 1;
  }
  std::fflush(nullptr);
  _exit(code);
}
const bool kIsWorker = RunWorkerIfAsked();

int FreePort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr));
  socklen_t len = sizeof(addr);
  getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  const int port = ntohs(addr.sin_port);
  close(fd);
  return port;
}

pid_t SpawnWorker(const std::string& options_path, int rank, int world, int port) {
  std::vector<std::string> env_strings;
  for (char** e = environ; *e; ++e) env_strings.emplace_back(*e);
  env_strings.push_back(std::string(kWorkerVariable) + "=" + options_path);
  env_strings.push_back("RANK=" + std::to_string(rank));
  env_strings.push_back("LOCAL_RANK=" + std::to_string(rank));
  env_strings.push_back("WORLD_SIZE=" + std::to_string(world));
  env_strings.push_back("MASTER_ADDR=127.0.0.1");
  env_strings.push_back("MASTER_PORT=" + std::to_string(port));
  env_strings.push_back("OMP_NUM_THREADS=1");
  std::vector<char*> envp;
  for (auto& s : env_strings) envp.push_back(s.data());
  envp.push_back(nullptr);
  std::string exe = "/proc/self/exe";
  std::vector<char*> argv = {exe.data(), nullptr};
  pid_t pid = -1;
  EXPECT_EQ(posix_spawn(&pid, "/proc/self/exe", nullptr, nullptr, argv.data(), envp.data()), 0);
  return pid;
}

TEST(DataParallel, TwoProcessesEndWithTheParametersOfOne) {
  ASSERT_FALSE(kIsWorker);
  test::TempDir dir;
  test::WriteTestInputs(dir.path(), 2, 2, 32);
  TrainOptions o = test::TinyTrainOptions(dir.path(), (dir / "one").string());
  o.batch = 4;
  o.mbstd_group = 2;     // groups of the global batch fall inside each process's slice
  o.total_kimg = 0.012;  // 3 steps: R1 on steps 0 and 2, adversarial on, CFG drop, GPC swaps
  o.kimg_per_tick = 0.012;
  o.snapshot_ticks = 1;
  o.face_drop_prob = 0.5;
  o.gpc_prob = 0.5;
  const TrainSummary one = Train(o, DistributedEnv{});

  TrainOptions t = o;
  t.out = (dir / "two").string();
  const std::string options_path = (dir / "two_options.json").string();
  WriteJsonAtomic(options_path, Json(t));
  const int port = FreePort();
  const pid_t a = SpawnWorker(options_path, 0, 2, port);
  const pid_t b = SpawnWorker(options_path, 1, 2, port);
  for (pid_t pid : {a, b}) {
    int status = 0;
    ASSERT_EQ(waitpid(pid, &status, 0), pid);
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "worker status " << status;
  }
  const std::string snapshot = FindLatestSnapshot(t.out);
  ASSERT_FALSE(snapshot.empty()) << "rank 0 wrote no snapshot";
  Generator g1 = LoadGenerator(one.last_snapshot), g2 = LoadGenerator(snapshot);
  auto p1 = g1->named_parameters();
  for (auto& p : g2->named_parameters()) {
    EXPECT_TRUE(torch::allclose(p.value(), p1[p.key()], 1e-4, 1e-5))
        << p.key() << " differs by " << (p.value() - p1[p.key()]).abs().max().item<double>();
  }
  for (auto& b : g2->named_buffers()) {
    EXPECT_TRUE(torch::allclose(b.value().to(torch::kDouble),
                                g1->named_buffers()[b.key()].to(torch::kDouble), 1e-4, 1e-5))
        << b.key();
  }
  // The statistics of rank 0 are those of the global batch.
  std::ifstream s1(fs::path(o.out) / "stats.jsonl"), s2(fs::path(t.out) / "stats.jsonl");
  std::string l1, l2;
  ASSERT_TRUE(std::getline(s1, l1) && std::getline(s2, l2));
  const Json j1 = Json::parse(l1), j2 = Json::parse(l2);
  for (const char* key : {"G/rgb", "G/mask", "G/seg", "G/uv", "D/loss"}) {
    EXPECT_NEAR(j1[key].get<double>(), j2[key].get<double>(), 1e-4) << key;
  }
  // Rank 1 wrote nothing of its own.
  EXPECT_EQ(std::distance(fs::directory_iterator(t.out), fs::directory_iterator()),
            std::distance(fs::directory_iterator(o.out), fs::directory_iterator()));
}

// Sets environment variables for one scope and restores them.
class ScopedEnv {
 public:
  explicit ScopedEnv(const std::vector<std::pair<std::string, std::string>>& vars) {
    for (const char* name : {"RANK", "WORLD_SIZE", "LOCAL_RANK", "SLURM_PROCID", "SLURM_NTASKS",
                             "SLURM_LOCALID", "MASTER_ADDR", "MASTER_PORT"}) {
      const char* v = std::getenv(name);
      saved_.emplace_back(name, v ? std::optional<std::string>(v) : std::nullopt);
      unsetenv(name);
    }
    for (const auto& [k, v] : vars) setenv(k.c_str(), v.c_str(), 1);
  }
  ~ScopedEnv() {
    for (const auto& [k, v] : saved_) {
      if (v) {
        setenv(k.c_str(), v->c_str(), 1);
      } else {
        unsetenv(k.c_str());
      }
    }
  }

 private:
  std::vector<std::pair<std::string, std::optional<std::string>>> saved_;
};

TEST(DataParallel, EnvironmentOfTorchrunAndSlurm) {
  {
    ScopedEnv env({});
    const DistributedEnv e = DistributedEnvFromEnvironment();
    EXPECT_EQ(e.world_size, 1);
    EXPECT_EQ(e.rank, 0);
  }
  {
    ScopedEnv env({{"RANK", "3"},
                   {"WORLD_SIZE", "4"},
                   {"LOCAL_RANK", "1"},
                   {"MASTER_ADDR", "node7"},
                   {"MASTER_PORT", "12345"}});
    const DistributedEnv e = DistributedEnvFromEnvironment();
    EXPECT_EQ(e.rank, 3);
    EXPECT_EQ(e.world_size, 4);
    EXPECT_EQ(e.local_rank, 1);
    EXPECT_EQ(e.master_addr, "node7");
    EXPECT_EQ(e.master_port, 12345);
  }
  {
    ScopedEnv env({{"SLURM_PROCID", "1"}, {"SLURM_NTASKS", "2"}, {"SLURM_LOCALID", "1"}});
    const DistributedEnv e = DistributedEnvFromEnvironment();
    EXPECT_EQ(e.rank, 1);
    EXPECT_EQ(e.world_size, 2);
    EXPECT_EQ(e.local_rank, 1);
  }
  {
    ScopedEnv env({{"RANK", "2"}, {"WORLD_SIZE", "2"}});
    EXPECT_THROW(DistributedEnvFromEnvironment(), OptionError);
  }
  {
    ScopedEnv env({{"RANK", "x"}, {"WORLD_SIZE", "2"}});
    EXPECT_THROW(DistributedEnvFromEnvironment(), OptionError);
  }
  // A global batch that the processes cannot share evenly is refused.
  TrainOptions o;
  o.data = "d";
  o.templates = "t";
  o.pca = "p";
  o.out = "o";
  o.batch = 3;
  DistributedEnv two;
  two.world_size = 2;
  try {
    Train(o, two);
    ADD_FAILURE() << "batch 3 over 2 processes accepted";
  } catch (const OptionError& e) {
    EXPECT_EQ(e.field(), "batch");
  }
}

}  // namespace
}  // namespace gh::model
