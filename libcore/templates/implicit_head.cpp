#include "templates/implicit_head.h"

#include "base/anatomy.h"

namespace gh::templates {
namespace {

using Eigen::Vector3d;
namespace an = gh::anatomy;

// Polynomial smooth minimum (blend width k, world units).
double SMin(double a, double b, double k) {
  double h = std::clamp(0.5 + 0.5 * (b - a) / k, 0.0, 1.0);
  return b + (a - b) * h - k * h * (1.0 - h);
}
double SMax(double a, double b, double k) { return -SMin(-a, -b, k); }

// Ellipsoid distance bound (exact on the surface, first order near it).
double Ellipsoid(const Vector3d& p, const Vector3d& centre, const Vector3d& radii) {
  Vector3d q = p - centre;
  double k0 = q.cwiseQuotient(radii).norm();
  double k1 = q.cwiseQuotient(radii.cwiseProduct(radii)).norm();
  if (k1 < 1e-12) return -radii.minCoeff();
  return k0 * (k0 - 1.0) / k1;
}

double Capsule(const Vector3d& p, const Vector3d& a, const Vector3d& b, double radius) {
  Vector3d pa = p - a, ba = b - a;
  double h = std::clamp(pa.dot(ba) / ba.squaredNorm(), 0.0, 1.0);
  return (pa - ba * h).norm() - radius;
}

// Rotation about x (pitch of a feature), angle in radians, applied around `centre`.
Vector3d RotX(const Vector3d& p, const Vector3d& centre, double angle) {
  Vector3d q = p - centre;
  double c = std::cos(angle), s = std::sin(angle);
  return centre + Vector3d(q.x(), c * q.y() - s * q.z(), s * q.y() + c * q.z());
}

double Cranium(const Vector3d& p) {
  return Ellipsoid(p, {0.0, an::kSkullCentreY, an::kSkullCentreZ},
                   {an::kSkullHalfWidth, an::kSkullHalfHeight, an::kSkullHalfDepth});
}

// Vertical elliptic cylinder of the neck, rounded off at its top inside the head.
double Neck(const Vector3d& p) {
  const double rx = an::kNeckRadius, rz = an::kNeckRadius * 0.93;
  Vector3d q(p.x(), 0.0, p.z() - an::kNeckCentreZ);
  double k0 = std::hypot(q.x() / rx, q.z() / rz);
  double k1 = std::hypot(q.x() / (rx * rx), q.z() / (rz * rz));
  double side = k1 < 1e-12 ? -rz : k0 * (k0 - 1.0) / k1;
  double top = p.y() - (-0.06);
  return std::max(side, top);
}

// One ear (side = +1 or -1): a flattened, backward-tilted disc standing off the skull, with the
// bowl of the concha carved into its outer face and a rim left around it.
double Ear(const Vector3d& p, double side) {
  Vector3d q(p.x() * side, p.y(), p.z());
  const Vector3d centre(an::kEarX + 0.012, an::kEarY, an::kEarZ);
  Vector3d r = RotX(q, centre, -0.25);
  double pinna = Ellipsoid(r, centre, {0.026, 0.5 * an::kEarHeight, 0.05});
  double lobe = Ellipsoid(r, centre + Vector3d(-0.004, -0.055, 0.008), {0.018, 0.028, 0.026});
  double ear = SMin(pinna, lobe, 0.01);
  double concha = Ellipsoid(r, centre + Vector3d(0.03, -0.004, 0.006), {0.02, 0.045, 0.028});
  ear = SMax(ear, -concha, 0.008);
  return ear;
}

double Nose(const Vector3d& p) {
  const Vector3d tip(0.0, an::kNoseTipY, an::kNoseTipZ - 0.024);
  double bridge = Capsule(p, {0.0, 0.055, 0.205}, tip + Vector3d(0.0, 0.012, 0.0), 0.013);
  double tip_ball = Ellipsoid(p, tip, {0.022, 0.022, 0.024});
  Vector3d q(std::abs(p.x()), p.y(), p.z());
  double ala =
      Ellipsoid(q, {0.026, an::kNoseTipY - 0.012, an::kNoseTipZ - 0.055}, {0.02, 0.018, 0.022});
  // The body of the nose, which roots the bridge and the tip in the face.
  double body =
      Ellipsoid(p, {0.0, an::kNoseTipY + 0.02, an::kNoseTipZ - 0.075}, {0.03, 0.06, 0.045});
  double nose = SMin(SMin(bridge, tip_ball, 0.02), body, 0.02);
  return SMin(nose, ala, 0.012);
}

double Lips(const Vector3d& p) {
  double upper = Ellipsoid(p, {0.0, an::kMouthY + 0.016, an::kMouthZ - 0.012}, {0.05, 0.017, 0.03});
  double lower =
      Ellipsoid(p, {0.0, an::kMouthY - 0.018, an::kMouthZ - 0.016}, {0.045, 0.018, 0.028});
  return SMin(upper, lower, 0.006);
}

double FaceMass(const Vector3d& p) {
  Vector3d q(std::abs(p.x()), p.y(), p.z());
  // Midface (cheeks, maxilla) and the jaw with the chin, then cheekbones and the brow ridge.
  double midface = Ellipsoid(p, {0.0, -0.035, 0.055}, {0.165, 0.17, 0.17});
  double jaw = Ellipsoid(p, {0.0, -0.145, 0.075}, {0.135, 0.095, 0.148});
  double chin = Ellipsoid(p, {0.0, an::kChinY + 0.04, 0.19}, {0.05, 0.042, 0.048});
  double cheek = Ellipsoid(q, {0.105, -0.015, 0.145}, {0.072, 0.05, 0.062});
  double brow = Ellipsoid(p, {0.0, 0.078, 0.175}, {0.135, 0.032, 0.063});
  double face = SMin(midface, jaw, 0.05);
  face = SMin(face, chin, 0.03);
  face = SMin(face, cheek, 0.03);
  face = SMin(face, brow, 0.03);
  return face;
}

}  // namespace

double FaceSdfWithoutEars(const Vector3d& p) {
  double head = SMin(Cranium(p), FaceMass(p), 0.04);
  head = SMin(head, Neck(p), 0.06);
  // Eye sockets: carve a hollow around each eye, then put the eyeball back in.
  Vector3d q(std::abs(p.x()), p.y(), p.z());
  const Vector3d eye(an::kEyeX, an::kEyeY, an::kEyeZ);
  double socket = Ellipsoid(q, eye + Vector3d(0.0, 0.004, 0.04), {0.046, 0.03, 0.035});
  head = SMax(head, -socket, 0.015);
  double eyeball = (q - eye).norm() - an::kEyeRadius;
  head = SMin(head, eyeball, 0.008);
  head = SMin(head, Nose(p), 0.018);
  head = SMin(head, Lips(p), 0.01);
  // The mouth line between the lips.
  double slit = Ellipsoid(p, {0.0, an::kMouthY, an::kMouthZ + 0.02}, {0.045, 0.0025, 0.025});
  head = SMax(head, -slit, 0.004);
  return head;
}

double FaceSdf(const Vector3d& p) {
  double head = FaceSdfWithoutEars(p);
  head = SMin(head, Ear(p, 1.0), 0.012);
  head = SMin(head, Ear(p, -1.0), 0.012);
  return head;
}

double HairSdf(const Vector3d& p) {
  double scalp = Cranium(p) - kHairOffset;
  // The curtain: a vertical elliptic cylinder under the occiput, closed at its top inside the
  // skull.
  const double rx = 0.178, rz = 0.215, cz = an::kSkullCentreZ - 0.012;
  double k0 = std::hypot(p.x() / rx, (p.z() - cz) / rz);
  double k1 = std::hypot(p.x() / (rx * rx), (p.z() - cz) / (rz * rz));
  double side = k1 < 1e-12 ? -rx : k0 * (k0 - 1.0) / k1;
  double curtain = std::max(side, p.y() - 0.0);
  return SMin(scalp, curtain, 0.06);
}

}  // namespace gh::templates
