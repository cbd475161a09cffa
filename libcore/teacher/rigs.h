#pragma once
// The cameras of the synthetic data: the studio dome of the captures, and the pose stream of each
// teacher subject.
#include <cstdint>
#include <random>
#include <vector>

#include "base/camera.h"

namespace gh::teacher {

// `count` cameras looking at the origin from `distance`, in rings above, level with and below the
// head and a few on top (EG3D orbit cameras, full-head focal length).
std::vector<Camera> CaptureDome(int count, double distance);

// Camera poses of a teacher subject: their own stream, seeded by the subject's seed, so that the
// shards of a data set agree with one run.
inline std::mt19937_64 SubjectPoseRng(uint32_t seed) {
  return std::mt19937_64(0x9E3779B97F4A7C15ull ^ seed);
}

}  // namespace gh::teacher
