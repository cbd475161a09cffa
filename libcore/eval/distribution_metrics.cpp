#include "eval/distribution_metrics.h"

#include <condition_variable>
#include <deque>
#include <exception>
#include <functional>
#include <mutex>
#include <random>
#include <thread>

#include "base/error.h"
#include "base/log.h"
#include "base/rng.h"
#include "eval/features.h"
#include "eval/metrics.h"
#include "io/dataset.h"
#include "model/train.h"
#include "teacher/teacher.h"

namespace gh::eval {

namespace {

constexpr int kRealBatch = 16;  // images per feature-extraction call for the reals
constexpr int kFakeBatch = 8;   // heads per generator call (and per swap roll)
constexpr int kQueueDepth = 2;  // batches made ahead of the feature extraction

// Runs produce(k) for k = 0 .. count-1 on a background thread, at most `depth` results ahead of
// consume(k, result) on this thread. An exception on either side stops both; it is rethrown here
// once the results made before it are consumed.
template <typename T>
void Pipelined(int count, int depth, const std::function<T(int)>& produce,
               const std::function<void(int, T&)>& consume) {
  std::mutex mu;
  std::condition_variable cv;
  std::deque<T> ready;
  bool stop = false;
  std::exception_ptr error;
  std::thread worker([&] {
    try {
      for (int k = 0; k < count; ++k) {
        {
          std::unique_lock<std::mutex> lock(mu);
          cv.wait(lock, [&] { return stop || static_cast<int>(ready.size()) < depth; });
          if (stop) return;
        }
        T item = produce(k);
        {
          std::lock_guard<std::mutex> lock(mu);
          ready.push_back(std::move(item));
        }
        cv.notify_all();
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(mu);
      error = std::current_exception();
      cv.notify_all();
    }
  });
  auto finish = [&] {
    {
      std::lock_guard<std::mutex> lock(mu);
      stop = true;
    }
    cv.notify_all();
    worker.join();
  };
  try {
    for (int k = 0; k < count; ++k) {
      T item;
      {
        std::unique_lock<std::mutex> lock(mu);
        cv.wait(lock, [&] { return !ready.empty() || error; });
        if (ready.empty()) std::rethrow_exception(error);
        item = std::move(ready.front());
        ready.pop_front();
      }
      cv.notify_all();
      consume(k, item);
    }
  } catch (...) {
    finish();
    throw;
  }
  finish();
}

// Running statistics of one image set, overall and split into front and back views.
struct ViewSplitStats {
  explicit ViewSplitStats(int dim) : all(dim), front(dim), back(dim) {}
  // features: count x dim, row-major, of the images whose back-view flags start at `is_back`.
  void Add(const std::vector<float>& features, int count, const std::vector<char>& is_back,
           size_t first) {
    const int dim = all.Dim();
    if (static_cast<int64_t>(features.size()) != static_cast<int64_t>(count) * dim) {
      throw Error("feature network returned " + std::to_string(features.size()) + " values for " +
                  std::to_string(count) + " images of " + std::to_string(dim));
    }
    for (int i = 0; i < count; ++i) {
      const float* f = features.data() + static_cast<size_t>(i) * dim;
      all.Add(f);
      (is_back[first + i] ? back : front).Add(f);
    }
  }
  FeatureStats all, front, back;
};

// The reals' cameras, in the order their images are read: a shuffled subset of the data set (its
// cameras are those of the images), or poses drawn for the procedural teacher.
struct RealPlan {
  std::vector<Camera> cameras;
  std::vector<std::string> image_paths;  // empty: render the procedural teacher
};

RealPlan PlanReals(const MetricsOptions& o) {
  RealPlan plan;
  if (!o.data.empty()) {
    const io::Dataset data = io::ReadDataset(o.data);
    std::vector<size_t> order(data.entries.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::mt19937_64 rng(123);
    std::shuffle(order.begin(), order.end(), rng);
    const size_t n = std::min<size_t>(order.size(), o.num_samples);
    for (size_t k = 0; k < n; ++k) {
      const io::DatasetEntry& e = data.entries[order[k]];
      plan.image_paths.push_back(data.ImagePath(e));
      plan.cameras.push_back(FromLabel(e.label));
    }
    return plan;
  }
  PoseSamplerOptions poses;
  std::mt19937_64 rng(321);
  for (int i = 0; i < o.num_samples; ++i) {
    const Pose pose = SamplePose(poses, rng);
    plan.cameras.push_back(OrbitCamera(pose.yaw_deg, pose.pitch_deg));
  }
  return plan;
}

// Real image `i` of the plan at the metric resolution.
Image RealImage(const RealPlan& plan, size_t i, int res) {
  if (plan.image_paths.empty()) {
    teacher::ProceduralTeacher teacher(LatentFromSeed(2000000u + static_cast<uint32_t>(i)));
    return teacher.Render(plan.cameras[i], res, res).rgb;
  }
  const std::string& path = plan.image_paths[i];
  Image img = ReadImage(path);
  if (img.channels != 3) throw InputError(path, "expected an RGB image");
  if (img.width != res || img.height != res) img = ResizeBilinear(img, res, res);
  return img;
}

// Generated images [start, start + count) for the distribution metrics: new seeds, the reals'
// cameras (as EG3D does), no truncation; with `swap` w_hair comes from another seed.
std::vector<Image> GenerateFakes(model::HeadRenderer& renderer, const std::vector<Camera>& cameras,
                                 int start, int count, int resolution, bool swap) {
  torch::NoGradGuard no_grad;  // per thread: this runs on the pipeline's worker
  std::vector<uint32_t> seeds(count);
  for (int i = 0; i < count; ++i) seeds[i] = 3000000u + start + i;
  std::vector<Camera> cams(cameras.begin() + start, cameras.begin() + start + count);
  torch::Tensor z = model::LatentsFromSeeds(seeds);
  auto [w_hair, w_face] = renderer.generator()->Map(z, model::CameraLabelsTensor(cams), 1.0);
  if (swap) {
    // Hair of another seed: the neighbour in the batch, or a seed outside it for a batch of one.
    w_hair = count > 1 ? torch::roll(w_hair, 1, 0)
                       : renderer.MapSeeds({4000000u + static_cast<uint32_t>(start)}, 1.0).first;
  }
  auto out = renderer.Synthesize(w_hair, w_face, 1.0);
  return renderer.RenderRgb(out, cams, resolution);
}

// Statistics of `count` images made in batches of `batch` by make_batch(first, size) on the
// pipeline's worker thread; their features are extracted and added here.
ViewSplitStats StreamStats(FeatureExtractor& fx, int count, int batch,
                           const std::function<std::vector<Image>(int, int)>& make_batch,
                           const std::vector<char>& is_back, const std::string& label) {
  ViewSplitStats stats(fx.Dim());
  Progress progress(label, count);
  Pipelined<std::vector<Image>>(
      (count + batch - 1) / batch, kQueueDepth,
      [&](int k) { return make_batch(k * batch, std::min(batch, count - k * batch)); },
      [&](int k, std::vector<Image>& images) {
        const int n = static_cast<int>(images.size());
        stats.Add(fx.Extract(images), n, is_back, static_cast<size_t>(k) * batch);
        progress.Step(n);
      });
  progress.Finish();
  return stats;
}

ViewSplitStats RealStats(FeatureExtractor& fx, const RealPlan& plan,
                         const std::vector<char>& is_back, int res, const std::string& label) {
  return StreamStats(
      fx, static_cast<int>(plan.cameras.size()), kRealBatch,
      [&](int first, int size) {
        std::vector<Image> images;
        for (int i = first; i < first + size; ++i) images.push_back(RealImage(plan, i, res));
        return images;
      },
      is_back, label);
}

ViewSplitStats FakeStats(FeatureExtractor& fx, model::HeadRenderer& renderer,
                         const std::vector<Camera>& cameras, const std::vector<char>& is_back,
                         int res, bool swap, const std::string& label) {
  return StreamStats(
      fx, static_cast<int>(cameras.size()), kFakeBatch,
      [&](int first, int size) { return GenerateFakes(renderer, cameras, first, size, res, swap); },
      is_back, label);
}

}  // namespace

nlohmann::json ComputeDistributionMetrics(const MetricsOptions& o, model::HeadRenderer& renderer,
                                          bool fid, bool fid_swap) {
  std::unique_ptr<FeatureExtractor> fx = o.feature_net.empty()
                                             ? MakeBuiltinExtractor()
                                             : MakeTorchScriptExtractor(o.feature_net, o.device);
  if (o.feature_net.empty()) {
    LogInfo(
        "no --feature-net: using the built-in feature space; the metric is named fd_builtin, "
        "not FID (give the Inception TorchScript file for FID)");
  }
  Timer timer;
  const RealPlan plan = PlanReals(o);
  std::vector<char> is_back;
  size_t num_back = 0;
  for (const Camera& cam : plan.cameras) {
    double yaw;
    YawPitchDeg(cam, &yaw, nullptr);
    is_back.push_back(IsBackView(yaw) ? 1 : 0);
    num_back += is_back.back();
  }
  const size_t num_front = is_back.size() - num_back;
  const ViewSplitStats real = RealStats(
      *fx, plan, is_back, o.metric_res,
      plan.image_paths.empty() ? "reals from the procedural teacher" : "reals from " + o.data);
  nlohmann::json results = nlohmann::json::object();
  const std::string m = fx->MetricName();
  if (fid) {
    const ViewSplitStats fake =
        FakeStats(*fx, renderer, plan.cameras, is_back, o.metric_res, false, "fakes");
    results[m + "_all"] = FrechetDistance(real.all, fake.all);
    if (num_front >= 2) results[m + "_front"] = FrechetDistance(real.front, fake.front);
    if (num_back >= 2) results[m + "_back"] = FrechetDistance(real.back, fake.back);
  }
  if (fid_swap) {
    const ViewSplitStats swapped =
        FakeStats(*fx, renderer, plan.cameras, is_back, o.metric_res, true, "swapped fakes");
    results[m + "_swap"] = FrechetDistance(real.all, swapped.all);
  }
  nlohmann::json line;
  line["metric"] = m;
  line["results"] = results;
  line["num_real"] = plan.cameras.size();
  line["num_gen"] = plan.cameras.size();
  line["num_front"] = num_front;
  line["num_back"] = num_back;
  line["resolution"] = o.metric_res;
  line["feature_net"] = o.feature_net.empty() ? "built-in" : o.feature_net;
  line["total_time"] = timer.Seconds();
  line["peak_rss_mb"] = PeakRssMb();
  return line;
}

}  // namespace gh::eval
