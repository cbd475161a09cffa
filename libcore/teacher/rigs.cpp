#include "teacher/rigs.h"

#include <algorithm>

namespace gh::teacher {

std::vector<Camera> CaptureDome(int count, double distance) {
  // Rings at three heights around the head (above, level, below) and a few cameras on top.
  const int top = std::max(2, count / 8);
  const int rest = count - top;
  const double ring_pitch[3] = {-40.0, -10.0, 20.0};  // degrees; negative looks from above
  std::vector<Camera> cams;
  for (int r = 0; r < 3; ++r) {
    const int n = rest / 3 + (r < rest % 3 ? 1 : 0);
    for (int j = 0; j < n; ++j) {
      const double yaw = -180.0 + 360.0 * (j + 0.5 * (r % 2)) / n;
      cams.push_back(OrbitCamera(yaw, ring_pitch[r], distance));
    }
  }
  for (int j = 0; j < top; ++j)
    cams.push_back(OrbitCamera(-180.0 + 360.0 * j / top, -70.0, distance));
  return cams;
}

}  // namespace gh::teacher
