// Speed of the CPU Gaussian renderer (forward and backward separately, projection included), on 1
// and 2 threads: 8,192 Gaussians at 128x128 in batches of 8, and 131,072 at 512x512 (the paper's
// size). Gaussians lie in a shell around a head-sized sphere, 0.5-3 px standard deviations.
//   build-x/bench/splat_bench --benchmark_counters_tabular=true
#include <benchmark/benchmark.h>
#include <torch/torch.h>

#include <chrono>

#include "splat/render.h"

namespace {

struct BenchScene {
  torch::Tensor means, quats, scales, opacities, features, world_from_cam, k_norm, background;
  gh::RasterSettings settings;
};

BenchScene MakeScene(int64_t count, int resolution, int64_t batch) {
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
  wfc[0][0] = 1;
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
  return s;
}

gh::RenderOutput Render(const BenchScene& s) {
  return gh::RenderGaussians(s.means, s.quats, s.scales, s.opacities, s.features, s.world_from_cam,
                             s.k_norm, s.background, s.settings);
}

double Seconds(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// Args: Gaussians per image, resolution, batch, threads.
void BM_SplatForward(benchmark::State& state) {
  at::set_num_threads(static_cast<int>(state.range(3)));
  BenchScene s = MakeScene(state.range(0), static_cast<int>(state.range(1)), state.range(2));
  for (torch::Tensor* t : {&s.means, &s.quats, &s.scales, &s.opacities, &s.features}) {
    t->requires_grad_(true);  // so the forward pass keeps its backward state, as in training
  }
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    gh::RenderOutput out = Render(s);
    benchmark::DoNotOptimize(out.features.data_ptr());
    state.SetIterationTime(Seconds(start, std::chrono::steady_clock::now()));
  }
  state.counters["s_per_image"] =
      benchmark::Counter(double(state.range(2)), benchmark::Counter::kIsIterationInvariantRate |
                                                     benchmark::Counter::kInvert);
}

void BM_SplatBackward(benchmark::State& state) {
  at::set_num_threads(static_cast<int>(state.range(3)));
  BenchScene s = MakeScene(state.range(0), static_cast<int>(state.range(1)), state.range(2));
  for (torch::Tensor* t :
       {&s.means, &s.quats, &s.scales, &s.opacities, &s.features, &s.background}) {
    t->requires_grad_(true);
  }
  const torch::Tensor weights =
      torch::rand({state.range(2), s.settings.height, s.settings.width, 3});
  for (auto _ : state) {
    gh::RenderOutput out = Render(s);
    const torch::Tensor loss = (out.features * weights).sum() + out.alpha.sum();
    const auto start = std::chrono::steady_clock::now();
    loss.backward();
    state.SetIterationTime(Seconds(start, std::chrono::steady_clock::now()));
    for (torch::Tensor* t : {&s.means, &s.quats, &s.scales, &s.opacities, &s.features}) {
      t->mutable_grad().reset();
    }
    s.background.mutable_grad().reset();
  }
  state.counters["s_per_image"] =
      benchmark::Counter(double(state.range(2)), benchmark::Counter::kIsIterationInvariantRate |
                                                     benchmark::Counter::kInvert);
}

void Cases(benchmark::internal::Benchmark* b) {
  for (int threads : {1, 2}) {
    b->Args({8192, 128, 8, threads});
    b->Args({131072, 512, 1, threads});
  }
  b->ArgNames({"gaussians", "res", "batch", "threads"});
  b->UseManualTime()->Unit(benchmark::kMillisecond)->MinTime(2.0);
}

BENCHMARK(BM_SplatForward)->Apply(Cases);
BENCHMARK(BM_SplatBackward)->Apply(Cases);

}  // namespace

BENCHMARK_MAIN();
