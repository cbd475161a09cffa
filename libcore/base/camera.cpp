#include "base/camera.h"

#include <cmath>
#include <fstream>
#include <iomanip>
#include <sstream>

#include "base/error.h"
#include "base/fileio.h"

namespace gh {

Eigen::Matrix4d Camera::CamFromWorld() const {
  Eigen::Matrix4d cam_from_world = Eigen::Matrix4d::Identity();
  const Eigen::Matrix3d r = world_from_cam.block<3, 3>(0, 0);
  cam_from_world.block<3, 3>(0, 0) = r.transpose();
  cam_from_world.block<3, 1>(0, 3) = -r.transpose() * world_from_cam.block<3, 1>(0, 3);
  return cam_from_world;
}

Eigen::Matrix3d Camera::PixelK(int width, int height) const {
  Eigen::Matrix3d k = k_norm;
  k.row(0) *= width;
  k.row(1) *= height;
  k.row(2) << 0, 0, 1;
  return k;
}

CameraLabel ToLabel(const Camera& camera) {
  CameraLabel label{};
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) label[r * 4 + c] = static_cast<float>(camera.world_from_cam(r, c));
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) label[16 + r * 3 + c] = static_cast<float>(camera.k_norm(r, c));
  return label;
}

Camera FromLabel(const float* label25) {
  for (int i = 0; i < 25; ++i) {
    if (!std::isfinite(label25[i])) {
      throw Error("camera label entry " + std::to_string(i) + " is not finite");
    }
  }
  Camera camera;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) camera.world_from_cam(r, c) = label25[r * 4 + c];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) camera.k_norm(r, c) = label25[16 + r * 3 + c];
  const Eigen::Matrix3d rot = camera.world_from_cam.block<3, 3>(0, 0);
  // Labels are stored as float32: allow float rounding in the rotation.
  if ((rot.transpose() * rot - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-3 ||
      rot.determinant() < 0) {
    throw Error("camera label: world_from_cam is not a rotation plus translation");
  }
  const Eigen::RowVector4d last = camera.world_from_cam.row(3);
  if ((last - Eigen::RowVector4d(0, 0, 0, 1)).cwiseAbs().maxCoeff() > 1e-6) {
    throw Error("camera label: last row of world_from_cam must be 0 0 0 1");
  }
  if (camera.k_norm(0, 0) <= 0 || camera.k_norm(1, 1) <= 0 ||
      std::abs(camera.k_norm(2, 2) - 1) > 1e-6 || camera.k_norm(1, 0) != 0 ||
      camera.k_norm(2, 0) != 0 || camera.k_norm(2, 1) != 0) {
    throw Error("camera label: intrinsics must be [fx 0 cx; 0 fy cy; 0 0 1] with fx, fy > 0");
  }
  return camera;
}

Camera FromLabel(const CameraLabel& label) { return FromLabel(label.data()); }

Camera OrbitCameraHV(double h, double v, double radius, const Eigen::Vector3d& pivot,
                     double focal_norm) {
  v = std::clamp(v, 1e-5, kPi - 1e-5);
  const double phi = std::acos(1.0 - 2.0 * v / kPi);
  const Eigen::Vector3d origin =
      pivot + radius * Eigen::Vector3d(std::sin(phi) * std::cos(kPi - h), std::cos(phi),
                                       std::sin(phi) * std::sin(kPi - h));
  const Eigen::Vector3d forward = (pivot - origin).normalized();
  const Eigen::Vector3d up(0, 1, 0);
  const Eigen::Vector3d right = -up.cross(forward).normalized();
  const Eigen::Vector3d up_cam = forward.cross(right).normalized();
  Camera camera;
  camera.world_from_cam.block<3, 1>(0, 0) = right;
  camera.world_from_cam.block<3, 1>(0, 1) = up_cam;
  camera.world_from_cam.block<3, 1>(0, 2) = forward;
  camera.world_from_cam.block<3, 1>(0, 3) = origin;
  camera.k_norm << focal_norm, 0, 0.5, 0, focal_norm, 0.5, 0, 0, 1;
  return camera;
}

Camera OrbitCamera(double yaw_deg, double pitch_deg, double radius, const Eigen::Vector3d& pivot,
                   double focal_norm) {
  return OrbitCameraHV(kPi / 2 + yaw_deg * kPi / 180.0, kPi / 2 + pitch_deg * kPi / 180.0, radius,
                       pivot, focal_norm);
}

void YawPitchDeg(const Camera& camera, double* yaw_deg, double* pitch_deg,
                 const Eigen::Vector3d& pivot) {
  const Eigen::Vector3d d = (camera.CentreInWorld() - pivot).normalized();
  const double phi = std::acos(std::clamp(d.y(), -1.0, 1.0));
  const double v = kPi * (1.0 - std::cos(phi)) / 2.0;
  const double h = kPi - std::atan2(d.z(), d.x());
  double yaw = (h - kPi / 2) * 180.0 / kPi;
  while (yaw > 180.0) yaw -= 360.0;
  while (yaw <= -180.0) yaw += 360.0;
  if (yaw_deg) *yaw_deg = yaw;
  if (pitch_deg) *pitch_deg = (v - kPi / 2) * 180.0 / kPi;
}

bool IsBackView(double yaw_deg) {
  double yaw = std::fmod(yaw_deg, 360.0);
  if (yaw > 180.0) yaw -= 360.0;
  if (yaw <= -180.0) yaw += 360.0;
  return std::abs(yaw) >= 90.0;
}

CameraLabel MirrorLabel(const CameraLabel& label) {
  CameraLabel out = label;
  for (int i : {1, 2, 3, 4, 8}) out[i] = -out[i];
  return out;
}

Camera Mirror(const Camera& camera) {
  Camera out = camera;
  for (int i : {1, 2, 3, 4, 8}) {
    const int r = i / 4, c = i % 4;
    out.world_from_cam(r, c) = -out.world_from_cam(r, c);
  }
  return out;
}

bool ProjectToPixel(const Camera& camera, int width, int height,
                    const Eigen::Vector3d& point_in_world, Eigen::Vector2d* pixel, double* depth) {
  const Eigen::Matrix4d cam_from_world = camera.CamFromWorld();
  const Eigen::Vector3d p =
      cam_from_world.block<3, 3>(0, 0) * point_in_world + cam_from_world.block<3, 1>(0, 3);
  if (depth) *depth = p.z();
  if (p.z() <= 1e-8) return false;
  const Eigen::Vector3d q = camera.PixelK(width, height) * (p / p.z());
  if (pixel) *pixel = q.head<2>();
  return true;
}

namespace {
// A studio camera that this pipeline can use: a pinhole (no distortion model is applied, so a
// non-zero one would be silently wrong), positive focal lengths, a rigid [R|t] with a sane
// translation, and a centre outside the head (world units; the head lies inside [-0.5, 0.5]^3).
void ValidateKrtCamera(const std::string& path, const KrtCamera& cam, size_t line) {
  const std::string where = "camera '" + cam.name + "' (line " + std::to_string(line) + "): ";
  if (cam.name.empty()) throw InputError(path, where + "empty camera name");
  const Eigen::Matrix3d& k = cam.k_pixels;
  if (!(k(0, 0) > 0 && k(1, 1) > 0)) {
    throw InputError(path, where + "focal lengths K[0][0] and K[1][1] must be positive");
  }
  if (k(1, 0) != 0 || k(2, 0) != 0 || k(2, 1) != 0 || k(2, 2) != 1) {
    throw InputError(path, where + "K must be upper triangular with K[2] = (0, 0, 1)");
  }
  if (std::abs(k(0, 1)) > 1e-6 * k(0, 0)) throw InputError(path, where + "K has a skew term");
  for (double d : cam.distortion) {
    if (d != 0) {
      throw InputError(path, where +
                                 "non-zero lens distortion is not supported (undistort the "
                                 "images and write zeros)");
    }
  }
  const Eigen::Matrix3d r = cam.cam_from_world.block<3, 3>(0, 0);
  const double orthogonality =
      (r * r.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  if (orthogonality > 1e-4 || r.determinant() < 0) {
    throw InputError(path, where + "R is not a rotation (R R^T differs from I by " +
                               std::to_string(orthogonality) + ", det " +
                               std::to_string(r.determinant()) + ")");
  }
  const Eigen::Vector3d t = cam.cam_from_world.block<3, 1>(0, 3);
  const double distance = (-r.transpose() * t).norm();
  constexpr double kMinDistance = 0.5, kMaxDistance = 1e3;
  if (!(distance >= kMinDistance && distance <= kMaxDistance)) {
    throw InputError(path, where + "camera centre lies " + std::to_string(distance) +
                               " world units from the head centre (expected " +
                               std::to_string(kMinDistance) + " to " +
                               std::to_string(kMaxDistance) + ")");
  }
}
}  // namespace

std::vector<KrtCamera> ReadKrt(const std::string& path) {
  const std::string text = ReadText(path);
  std::istringstream in(text);
  in.imbue(std::locale::classic());
  std::vector<std::string> lines;
  std::string line;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    lines.push_back(line);
  }
  std::vector<KrtCamera> cameras;
  size_t i = 0;
  auto skip_blank = [&] {
    while (i < lines.size() && lines[i].find_first_not_of(" \t") == std::string::npos) ++i;
  };
  auto read_numbers = [&](int count, const char* what) {
    if (i >= lines.size()) {
      throw InputError(path, "unexpected end of file, expected " + std::string(what));
    }
    std::istringstream ls(lines[i]);
    ls.imbue(std::locale::classic());
    std::vector<double> values;
    double v;
    while (ls >> v) values.push_back(v);
    if (static_cast<int>(values.size()) != count || !ls.eof()) {
      throw InputError(path, "line " + std::to_string(i + 1) + ": expected " +
                                 std::to_string(count) + " numbers (" + what + ")");
    }
    for (double x : values) {
      if (!std::isfinite(x))
        throw InputError(path, "line " + std::to_string(i + 1) + ": not finite");
    }
    ++i;
    return values;
  };
  skip_blank();
  while (i < lines.size()) {
    KrtCamera cam;
    const size_t first_line = i + 1;
    std::string name = lines[i];
    name.erase(0, name.find_first_not_of(" \t"));
    name.erase(name.find_last_not_of(" \t") + 1);
    cam.name = name;
    ++i;
    for (int r = 0; r < 3; ++r) {
      auto row = read_numbers(3, "a row of K");
      for (int c = 0; c < 3; ++c) cam.k_pixels(r, c) = row[c];
    }
    auto dist = read_numbers(5, "5 distortion coefficients");
    for (int c = 0; c < 5; ++c) cam.distortion[c] = dist[c];
    for (int r = 0; r < 3; ++r) {
      auto row = read_numbers(4, "a row of [R|t]");
      for (int c = 0; c < 4; ++c) cam.cam_from_world(r, c) = row[c];
    }
    ValidateKrtCamera(path, cam, first_line);
    for (const auto& other : cameras) {
      if (other.name == cam.name) {
        throw InputError(path, "line " + std::to_string(first_line) + ": camera name '" + cam.name +
                                   "' appears twice");
      }
    }
    cameras.push_back(cam);
    skip_blank();
  }
  if (cameras.empty()) throw InputError(path, "no cameras in KRT file");
  return cameras;
}

void WriteKrt(const std::string& path, const std::vector<KrtCamera>& cameras) {
  std::ostringstream out;
  out.imbue(std::locale::classic());
  out << std::setprecision(17);
  for (const auto& cam : cameras) {
    out << cam.name << "\n";
    for (int r = 0; r < 3; ++r)
      out << cam.k_pixels(r, 0) << " " << cam.k_pixels(r, 1) << " " << cam.k_pixels(r, 2) << "\n";
    for (int c = 0; c < 5; ++c) out << cam.distortion[c] << (c < 4 ? " " : "\n");
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) out << cam.cam_from_world(r, c) << (c < 3 ? " " : "\n");
    }
    out << "\n";
  }
  WriteTextAtomic(path, out.str());
}

Camera CameraFromKrt(const KrtCamera& krt, int width, int height) {
  Camera camera;
  Eigen::Matrix3d k = krt.k_pixels;
  k(0, 2) += 0.5;  // Multiface pixel centres sit at integers, ours at +0.5
  k(1, 2) += 0.5;
  camera.k_norm = k;
  camera.k_norm.row(0) /= width;
  camera.k_norm.row(1) /= height;
  camera.k_norm.row(2) << 0, 0, 1;
  Eigen::Matrix4d cam_from_world = Eigen::Matrix4d::Identity();
  cam_from_world.block<3, 4>(0, 0) = krt.cam_from_world;
  const Eigen::Matrix3d r = cam_from_world.block<3, 3>(0, 0);
  camera.world_from_cam.setIdentity();
  camera.world_from_cam.block<3, 3>(0, 0) = r.transpose();
  camera.world_from_cam.block<3, 1>(0, 3) = -r.transpose() * cam_from_world.block<3, 1>(0, 3);
  return camera;
}

KrtCamera KrtFromCamera(const Camera& camera, int width, int height, const std::string& name) {
  KrtCamera krt;
  krt.name = name;
  krt.k_pixels = camera.PixelK(width, height);
  krt.k_pixels(0, 2) -= 0.5;
  krt.k_pixels(1, 2) -= 0.5;
  krt.cam_from_world = camera.CamFromWorld().block<3, 4>(0, 0);
  return krt;
}

namespace {
// Portable draws (std::uniform_real_distribution differs between standard libraries).
double Uniform01(std::mt19937_64& rng) { return (rng() >> 11) * (1.0 / 9007199254740992.0); }
double StandardNormal(std::mt19937_64& rng) {
  const double u1 = std::max(Uniform01(rng), 1e-300);
  const double u2 = Uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
}
}  // namespace

Pose SamplePose(const PoseSamplerOptions& options, std::mt19937_64& rng) {
  Pose pose;
  pose.yaw_deg = -180.0 + 360.0 * Uniform01(rng);
  if (options.pitch_uniform) {
    pose.pitch_deg = -options.pitch_max_deg + 2.0 * options.pitch_max_deg * Uniform01(rng);
  } else {
    pose.pitch_deg = options.pitch_mean_deg + options.pitch_std_deg * StandardNormal(rng);
    pose.pitch_deg = std::clamp(pose.pitch_deg, -options.pitch_max_deg, options.pitch_max_deg);
  }
  return pose;
}

}  // namespace gh
