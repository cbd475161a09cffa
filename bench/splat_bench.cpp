// Speed of the CPU Gaussian renderer, forward and backward separately (projection, binning and
// the autograd wrapper included), on 1 and 2 threads: 8,192 Gaussians at 128x128 in batches of 8
// (reported per image), and 131,072 at 512x512 (one image, the paper's size). Gaussians lie in a
// shell around a head-sized sphere, 0.5-3 px standard deviations, opacities 0.2-1.
// Prints one table: medians over repetitions (robust to other jobs on the machine) of wall-clock
// and process CPU time (all threads), and the load average before and after.
//   build-x/bench/splat_bench [seconds per measurement, default 2] [thread counts, default 1,2]
//   build-x/bench/splat_bench --device cuda [seconds]: the CUDA kernels (CUDA builds), the same
//   scenes plus 131k at batch 8, wall time with the device synchronised (target <= 2 ms at 131k).
// GH_SPLAT_PHASES=1 in the environment prints each pass's phase timings to stderr.
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <string>
#include <vector>

#include "splat/render.h"

namespace {

struct BenchScene {
  torch::Tensor means, quats, scales, opacities, features, world_from_cam, k_norm, background;
  gh::splat::RasterSettings settings;
};

BenchScene MakeScene(int64_t count, int resolution, int64_t batch,
                     const torch::Device& device = torch::kCPU) {
  torch::manual_seed(1234);
  BenchScene s;
  s.settings.width = s.settings.height = resolution;
  const double focal_norm = 4.2647, distance = 2.7;
  const double pixels_per_unit = focal_norm * resolution / distance;
  const torch::Tensor dir = torch::nn::functional::normalize(
      torch::randn({batch, count, 3}), torch::nn::functional::NormalizeFuncOptions().dim(2));
  const torch::Tensor radius = 0.24 + 0.03 * torch::rand({batch, count, 1});
  s.means = dir * radius;
  s.quats = torch::randn({batch, count, 4});
  const torch::Tensor sigma_px = 0.5 + 2.5 * torch::rand({batch, count, 3});
  s.scales = sigma_px / pixels_per_unit;
  s.opacities = 0.2 + 0.8 * torch::rand({batch, count});
  s.features = torch::rand({batch, count, 3});
  // Frontal cameras at the orbit radius, OpenCV axes: looking along -z from +z.
  torch::Tensor wfc = torch::eye(4);
  wfc[1][1] = -1;
  wfc[2][2] = -1;
  wfc[2][3] = distance;
  s.world_from_cam = wfc.expand({batch, 4, 4}).contiguous();
  s.k_norm =
      torch::tensor({float(focal_norm), 0.f, 0.5f, 0.f, float(focal_norm), 0.5f, 0.f, 0.f, 1.f})
          .view({1, 3, 3})
          .expand({batch, 3, 3})
          .contiguous();
  s.background = torch::ones({batch, 3});
  for (torch::Tensor* t : {&s.means, &s.quats, &s.scales, &s.opacities, &s.features,
                           &s.world_from_cam, &s.k_norm, &s.background}) {
    *t = t->to(device).contiguous();
  }
  for (torch::Tensor* t :
       {&s.means, &s.quats, &s.scales, &s.opacities, &s.features, &s.background}) {
    t->requires_grad_(true);  // so the forward pass keeps its backward state, as in training
  }
  return s;
}

struct Clock {
  std::chrono::steady_clock::time_point wall = std::chrono::steady_clock::now();
  double cpu = CpuSeconds();
  static double CpuSeconds() {
    timespec t;
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
    return t.tv_sec + 1e-9 * t.tv_nsec;
  }
  // {wall, cpu} seconds since construction.
  std::pair<double, double> Elapsed() const {
    return {std::chrono::duration<double>(std::chrono::steady_clock::now() - wall).count(),
            CpuSeconds() - cpu};
  }
};

double Median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

std::string LoadAverage() {
  std::ifstream in("/proc/loadavg");
  std::string a, b, c;
  in >> a >> b >> c;
  return a + " " + b + " " + c;
}

// One benchmark scene: count Gaussians at resolution^2 pixels in batches of `batch`.
struct Case {
  const char* name;
  int64_t count;
  int resolution;
  int64_t batch;
  double target_ms;  // per image, forward plus backward
};

struct Row {
  double fwd_wall, fwd_cpu, bwd_wall, bwd_cpu;  // ms per image, medians
  int reps;
};

Row Measure(int64_t count, int resolution, int64_t batch, int threads, double seconds) {
  at::set_num_threads(threads);
  BenchScene s = MakeScene(count, resolution, batch);
  const torch::Tensor weights = torch::rand({batch, resolution, resolution, 3});
  std::vector<double> fw, fc, bw, bc;
  const Clock budget;
  for (int rep = -1; rep < 3 || budget.Elapsed().first < seconds; ++rep) {  // rep -1: warm-up
    const Clock forward;
    const gh::splat::RenderOutput out =
        gh::splat::RenderGaussians(s.means, s.quats, s.scales, s.opacities, s.features,
                                   s.world_from_cam, s.k_norm, s.background, s.settings);
    const auto [f_wall, f_cpu] = forward.Elapsed();
    const torch::Tensor loss = (out.features * weights).sum() + out.alpha.sum();
    const Clock backward;
    loss.backward();
    const auto [b_wall, b_cpu] = backward.Elapsed();
    for (torch::Tensor* t :
         {&s.means, &s.quats, &s.scales, &s.opacities, &s.features, &s.background}) {
      t->mutable_grad().reset();
    }
    if (rep < 0) continue;
    fw.push_back(f_wall);
    fc.push_back(f_cpu);
    bw.push_back(b_wall);
    bc.push_back(b_cpu);
  }
  const double per_image_ms = 1e3 / double(batch);
  return {Median(fw) * per_image_ms, Median(fc) * per_image_ms, Median(bw) * per_image_ms,
          Median(bc) * per_image_ms, static_cast<int>(fw.size())};
}

#if defined(GH_WITH_CUDA)
// The CUDA path: wall time with the device synchronised around each pass, ms per image.
Row MeasureCuda(int64_t count, int resolution, int64_t batch, double seconds) {
  const torch::Device device(torch::kCUDA);
  BenchScene s = MakeScene(count, resolution, batch, device);
  const torch::Tensor weights = torch::rand({batch, resolution, resolution, 3}).to(device);
  std::vector<double> fw, bw;
  const Clock budget;
  for (int rep = -3; rep < 10 || budget.Elapsed().first < seconds; ++rep) {  // 3 warm-ups
    torch::cuda::synchronize();
    const Clock forward;
    const gh::splat::RenderOutput out =
        gh::splat::RenderGaussians(s.means, s.quats, s.scales, s.opacities, s.features,
                                   s.world_from_cam, s.k_norm, s.background, s.settings);
    const torch::Tensor loss = (out.features * weights).sum() + out.alpha.sum();
    torch::cuda::synchronize();
    const double f_wall = forward.Elapsed().first;
    const Clock backward;
    loss.backward();
    torch::cuda::synchronize();
    const double b_wall = backward.Elapsed().first;
    for (torch::Tensor* t :
         {&s.means, &s.quats, &s.scales, &s.opacities, &s.features, &s.background}) {
      t->mutable_grad().reset();
    }
    if (rep < 0) continue;
    fw.push_back(f_wall);
    bw.push_back(b_wall);
  }
  const double per_image_ms = 1e3 / double(batch);
  return {Median(fw) * per_image_ms, 0.0, Median(bw) * per_image_ms, 0.0,
          static_cast<int>(fw.size())};
}

int RunCuda(double seconds) {
  if (!torch::cuda::is_available()) {
    std::fprintf(stderr, "splat_bench: --device cuda but LibTorch sees no CUDA device\n");
    return 2;
  }
  std::printf(
      "splat_bench: CUDA Gaussian renderer, ms per image (median, device synchronised), "
      "projection and the loss included\n\n");
  std::printf("%-24s %5s | %9s %9s %9s | %7s\n", "case", "reps", "fwd", "bwd", "sum", "target");
  const Case cases[] = {{"8k, 128x128, batch 8", 8192, 128, 8, 0.0},
                        {"131k, 512x512, batch 1", 131072, 512, 1, 2.0},
                        {"131k, 512x512, batch 8", 131072, 512, 8, 2.0}};
  for (const Case& c : cases) {
    const Row r = MeasureCuda(c.count, c.resolution, c.batch, seconds);
    std::printf("%-24s %5d | %9.3f %9.3f %9.3f | %7.1f\n", c.name, r.reps, r.fwd_wall, r.bwd_wall,
                r.fwd_wall + r.bwd_wall, c.target_ms);
  }
  return 0;
}
#endif  // GH_WITH_CUDA

}  // namespace

int main(int argc, char** argv) {
  // --device cuda (anywhere): the CUDA benchmark; the other arguments stay positional.
  std::vector<std::string> args;
  std::string device = "cpu";
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--device" && i + 1 < argc) {
      device = argv[++i];
    } else if (a.rfind("--device=", 0) == 0) {
      device = a.substr(9);
    } else {
      args.push_back(a);
    }
  }
  const double seconds = args.size() > 0 ? std::stod(args[0]) : 2.0;
  if (device.rfind("cuda", 0) == 0) {
#if defined(GH_WITH_CUDA)
    return RunCuda(seconds);
#else
    std::fprintf(stderr,
                 "splat_bench: --device %s but this build has no CUDA kernels "
                 "(GH_CUDA=OFF)\n",
                 device.c_str());
    return 2;
#endif
  } else if (device != "cpu") {
    std::fprintf(stderr, "splat_bench: --device must be cpu or cuda, got '%s'\n", device.c_str());
    return 2;
  }
  std::vector<int> thread_counts;
  for (const char c : std::string(args.size() > 1 ? args[1] : "1,2")) {
    if (c >= '1' && c <= '9') thread_counts.push_back(c - '0');
  }
  std::printf("splat_bench: CPU Gaussian renderer, ms per image (median), projection included\n");
  std::printf("load average before: %s\n\n", LoadAverage().c_str());
  std::printf("%-24s %7s %5s | %9s %9s | %9s %9s | %9s %9s | %7s\n", "case", "threads", "reps",
              "fwd wall", "fwd cpu", "bwd wall", "bwd cpu", "sum wall", "sum cpu", "target");
  const Case cases[] = {{"8k, 128x128, batch 8", 8192, 128, 8, 6.0},
                        {"131k, 512x512, batch 1", 131072, 512, 1, 100.0}};
  for (const Case& c : cases) {
    double wall_1 = 0;
    for (int threads : thread_counts) {
      const Row r = Measure(c.count, c.resolution, c.batch, threads, seconds);
      const double wall = r.fwd_wall + r.bwd_wall;
      if (threads == 1) wall_1 = wall;
      std::printf("%-24s %7d %5d | %9.2f %9.2f | %9.2f %9.2f | %9.2f %9.2f | %7.1f", c.name,
                  threads, r.reps, r.fwd_wall, r.fwd_cpu, r.bwd_wall, r.bwd_cpu, wall,
                  r.fwd_cpu + r.bwd_cpu, c.target_ms);
      if (threads == 2 && wall_1 > 0) std::printf("  (speed-up %.2fx)", wall_1 / wall);
      std::printf("\n");
    }
  }
  std::printf("\nload average after: %s\n", LoadAverage().c_str());
  std::printf("cpu = process CPU time of all threads; with 2 threads it exceeds wall time.\n");
  return 0;
}
