// Teacher speed: images per second at 128x128 and 512x512, antialiased, with the per-subject SDF
// bake counted separately and amortised over the views of a subject.
//   teacher_bench [--subjects N] [--views K] [--threads T]
// Run with OMP_NUM_THREADS=2 (or --threads 2) for the 2-core figure.
#include <omp.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <random>

#include "base/camera.h"
#include "base/log.h"
#include "base/rng.h"
#include "teacher/style.h"
#include "teacher/teacher.h"

int main(int argc, char** argv) {
  int subjects = 4, views = 8, threads = 0;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--subjects")) subjects = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--views")) views = std::atoi(argv[i + 1]);
    if (!std::strcmp(argv[i], "--threads")) threads = std::atoi(argv[i + 1]);
  }
  if (threads > 0) omp_set_num_threads(threads);
  std::printf("teacher_bench: %d subjects x %d views, %d threads\n", subjects, views,
              omp_get_max_threads());
  gh::Timer corr_timer;
  const gh::teacher::HairFaceCorrelation c = gh::teacher::MeasureHairFaceCorrelation(0, 10000);
  std::printf(
      "hair length correlation over %d seeds: jaw width %.3f, brow ridge %.3f, masculinity %.3f "
      "(%.2fs)\n",
      c.count, c.length_vs_jaw, c.length_vs_brow, c.length_vs_masculinity, corr_timer.Seconds());
  gh::PoseSamplerOptions sampler;
  for (int res : {128, 512}) {
    double bake = 0.0, render = 0.0, render_cpu = 0.0;
    int images = 0;
    for (int s = 0; s < subjects; ++s) {
      gh::Timer t;
      const gh::teacher::ProceduralTeacher teacher(gh::LatentFromSeed(100 + s));
      bake += t.Seconds();
      std::mt19937_64 rng(s);
      for (int v = 0; v < views; ++v) {
        const gh::Pose pose = gh::SamplePose(sampler, rng);
        gh::Timer r;
        const std::clock_t c0 = std::clock();
        const gh::teacher::TeacherRender out =
            teacher.Render(gh::OrbitCamera(pose.yaw_deg, pose.pitch_deg), res, res);
        render_cpu += static_cast<double>(std::clock() - c0) / CLOCKS_PER_SEC;
        render += r.Seconds();
        ++images;
        if (out.rgb.empty()) return 1;
      }
    }
    std::printf(
        "%dx%d: render %.3f s/image (%.2f images/s), bake %.3f s/subject; with the bake over %d "
        "views: %.2f images/s\n",
        res, res, render / images, images / render, bake / subjects, views,
        images / (render + bake));
    // On a shared machine wall time includes waiting; CPU time says what the cores would do alone.
    std::printf("%dx%d: %.3f CPU-seconds per image -> %.2f images/s on %d idle cores\n", res, res,
                render_cpu / images, omp_get_max_threads() * images / render_cpu,
                omp_get_max_threads());
  }
  return 0;
}
