#pragma once
// Cameras in the EG3D / PanoHead convention (../shared/notes/conventions.md):
// world +y up, face toward +z; camera frame OpenCV (x right, y down, z forward); a label is 25
// floats: world_from_cam (4x4 row-major) then the 3x3 intrinsics normalised by the image size.
// Pixel (row i, column j) has its centre at (j + 0.5, i + 0.5).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <random>
#include <string>
#include <vector>

namespace gh {

constexpr double kPi = 3.14159265358979323846;
constexpr double kWorldUnitsPerMetre = 2.6827;  // EG3D world = FLAME metres x 2.6827
constexpr double kWorldUnitsPerMm = kWorldUnitsPerMetre / 1000.0;
constexpr double kDefaultFocalNorm = 4.2647;  // fx / W of the full-head cameras
constexpr double kOrbitRadius = 2.7;          // EG3D / PanoHead camera distance

using CameraLabel = std::array<float, 25>;

struct Camera {
  Eigen::Matrix4d world_from_cam = Eigen::Matrix4d::Identity();
  // Intrinsics normalised by the image size: fx/W, cx/W on row 0; fy/H, cy/H on row 1.
  Eigen::Matrix3d k_norm = Eigen::Matrix3d::Identity();

  Eigen::Matrix4d CamFromWorld() const;
  Eigen::Vector3d CentreInWorld() const { return world_from_cam.block<3, 1>(0, 3); }
  // Intrinsics in pixels for a width x height image (same field of view at any resolution).
  Eigen::Matrix3d PixelK(int width, int height) const;
};

CameraLabel ToLabel(const Camera& camera);
Camera FromLabel(const float* label25);  // throws gh::Error if not finite or not a rigid transform
Camera FromLabel(const CameraLabel& label);

// EG3D LookAtPoseSampler: horizontal angle h, vertical angle v (radians), frontal at h = v = pi/2.
Camera OrbitCameraHV(double h, double v, double radius = kOrbitRadius,
                     const Eigen::Vector3d& pivot = Eigen::Vector3d::Zero(),
                     double focal_norm = kDefaultFocalNorm);
// Same, with yaw/pitch in degrees, 0 = frontal; positive yaw moves the camera toward +x.
Camera OrbitCamera(double yaw_deg, double pitch_deg, double radius = kOrbitRadius,
                   const Eigen::Vector3d& pivot = Eigen::Vector3d::Zero(),
                   double focal_norm = kDefaultFocalNorm);
// Yaw and pitch (degrees) of the camera centre seen from `pivot`; inverse of OrbitCamera.
void YawPitchDeg(const Camera& camera, double* yaw_deg, double* pitch_deg,
                 const Eigen::Vector3d& pivot = Eigen::Vector3d::Zero());
// Yaw folded into (-180, 180]; front view if |yaw| < 90.
bool IsBackView(double yaw_deg);

// Left-right mirror of the image: negates label entries [1, 2, 3, 4, 8].
CameraLabel MirrorLabel(const CameraLabel& label);
Camera Mirror(const Camera& camera);

// Projects a world point; returns false when behind the camera (z <= 1e-8).
// pixel is in continuous coordinates (x = column, y = row), pixel centres at +0.5.
bool ProjectToPixel(const Camera& camera, int width, int height,
                    const Eigen::Vector3d& point_in_world, Eigen::Vector2d* pixel,
                    double* depth = nullptr);

// A studio camera as in Multiface KRT files: K in pixels with pixel centres at integers.
struct KrtCamera {
  std::string name;
  Eigen::Matrix3d k_pixels = Eigen::Matrix3d::Identity();
  std::array<double, 5> distortion{0, 0, 0, 0, 0};
  Eigen::Matrix<double, 3, 4> cam_from_world = Eigen::Matrix<double, 3, 4>::Zero();
};

std::vector<KrtCamera> ReadKrt(const std::string& path);  // throws InputError with path and line
void WriteKrt(const std::string& path, const std::vector<KrtCamera>& cameras);  // atomic
// Conversions with the +0.5 pixel-centre shift between the two conventions.
Camera CameraFromKrt(const KrtCamera& krt, int width, int height);
KrtCamera KrtFromCamera(const Camera& camera, int width, int height, const std::string& name);

// The 360-degree pose sampler: yaw uniform over the full circle; pitch from a normal distribution
// (mean, std, clamped to +-max) or uniform in [-max, max].
struct PoseSamplerOptions {
  double pitch_mean_deg = 0.0;            // degrees, mean camera pitch (positive looks from below)
  double pitch_std_deg = 10.0;            // degrees, std of the normal pitch distribution
  double pitch_max_deg = 30.0;            // degrees, |pitch| bound (clamp, or the uniform range)
  bool pitch_uniform = false;             // uniform pitch in [-max, max] instead of the normal
  double radius = kOrbitRadius;           // world units, camera distance from the origin
  double focal_norm = kDefaultFocalNorm;  // fx / W
};
struct Pose {
  double yaw_deg = 0.0;
  double pitch_deg = 0.0;
};
Pose SamplePose(const PoseSamplerOptions& options, std::mt19937_64& rng);

}  // namespace gh
