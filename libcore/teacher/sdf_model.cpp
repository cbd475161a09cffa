#include "teacher/sdf_model.h"

#include <algorithm>

#include "base/anatomy.h"
#include "teacher/teacher.h"

namespace gh::teacher::internal {
namespace a = gh::anatomy;

namespace {
uint32_t HashStyle(const teacher::TeacherStyle& s) {
  const double values[] = {s.masculinity, s.jaw_half_width, s.hair_length, s.curliness,
                           s.skin_rgb[0], s.hair_rgb[1],    s.part_x,      s.nose_length};
  uint32_t h = 2166136261u;
  for (double v : values) {
    const int64_t q = static_cast<int64_t>(std::llround(v * 1e6));
    for (int b = 0; b < 8; ++b) {
      h ^= static_cast<uint32_t>((q >> (8 * b)) & 0xff);
      h *= 16777619u;
    }
  }
  return h;
}
V3 Mirror(const V3& p) { return V3(std::fabs(p.x()), p.y(), p.z()); }  // bilateral symmetry
}  // namespace

HeadModel::HeadModel(const teacher::TeacherStyle& s) : style_(s), noise_seed_(HashStyle(s)) {
  const float sx = s.skull_scale_x, sy = s.skull_scale_y, sz = s.skull_scale_z;
  skull_c = V3(0.0f, a::kSkullCentreY, a::kSkullCentreZ);
  skull_r = V3(a::kSkullHalfWidth * sx, a::kSkullHalfHeight * sy, a::kSkullHalfDepth * sz);
  // Lower face: the jaw mass and the chin end at kChinY.
  jaw_c = V3(0.0f, -0.085f, 0.06f);
  jaw_r = V3(s.jaw_half_width, 0.15f, 0.175f);
  chin_c = V3(0.0f, a::kChinY + 0.045f, 0.165f);
  chin_r = V3(s.chin_width, 0.045f, 0.055f);
  cheek_c = V3(0.095f, -0.005f, 0.14f);
  cheek_r = V3(0.075f, 0.05f, 0.07f) * static_cast<float>(s.cheek_fullness);
  brow_c = V3(0.0f, 0.085f, 0.19f + 0.5f * s.brow_ridge);
  brow_r = V3(0.12f, 0.028f, 0.04f);
  // Nose: bridge, tip (at kNoseTipZ), alar wings and nostrils.
  const float nl = s.nose_length, nw = s.nose_width;
  nose_tip_c = V3(0.0f, a::kNoseTipY + 0.003f, a::kNoseTipZ - 0.028f + 0.03f * (nl - 1.0f));
  nose_a = V3(0.0f, 0.045f, 0.222f);
  nose_b = V3(0.0f, nose_tip_c.y() + 0.012f, nose_tip_c.z() - 0.012f);
  alar_c = V3(0.024f * nw, a::kNoseTipY - 0.007f, nose_tip_c.z() - 0.027f);
  nostril_c = V3(0.011f * nw, a::kNoseTipY - 0.021f, nose_tip_c.z() - 0.012f);
  nostril_r = V3(0.007f * nw, 0.004f, 0.009f);
  // Eyes in their sockets; lids leave an opening of eye_open_up + eye_open_down.
  const float es = s.eye_scale;
  eye_c[0] = V3(-a::kEyeX, a::kEyeY, a::kEyeZ);
  eye_c[1] = V3(a::kEyeX, a::kEyeY, a::kEyeZ);
  eye_r = a::kEyeRadius;
  eye_open_up = 0.011f * es;
  eye_open_down = 0.016f * es;
  socket_c = V3(a::kEyeX, a::kEyeY + 0.001f, a::kEyeZ + 0.032f);
  socket_r = V3(0.038f, 0.024f * es, 0.026f);
  // Lips around kMouthY.
  const float lf = s.lip_fullness;
  lip_up_c = V3(0.0f, a::kMouthY + 0.014f, a::kMouthZ - 0.009f);
  lip_up_r = V3(0.048f, 0.013f * lf, 0.024f);
  lip_lo_c = V3(0.0f, a::kMouthY - 0.013f, a::kMouthZ - 0.015f);
  lip_lo_r = V3(0.043f, 0.015f * lf, 0.024f);
  mouth_c = V3(0.0f, a::kMouthY + 0.0005f, a::kMouthZ + 0.006f);
  mouth_r = V3(0.05f, 0.0022f, 0.03f);
  // Ears: a flattened ellipsoid with a hollow (concha) facing outward.
  const float ers = s.ear_scale;
  ear_c = V3(a::kEarX + 0.01f, a::kEarY, a::kEarZ);
  ear_r = V3(0.018f, 0.5f * a::kEarHeight * ers, 0.045f * ers);
  concha_c = V3(a::kEarX + 0.032f, a::kEarY - 0.005f, a::kEarZ + 0.005f);
  concha_r = V3(0.012f, 0.05f * ers, 0.026f * ers);
  neck_rx = a::kNeckRadius * s.neck_scale;
  neck_rz = 0.9f * neck_rx;
  neck_cz = a::kNeckCentreZ;
  // Hair.
  hair_t = s.hair_volume;
  hanging = !s.ponytail && !s.bun && s.hair_end_y < a::kNapeY - 1e-3;
  curl_amp = s.curliness > 0.05 ? 0.013f * s.curliness : 0.0f;
  curl_freq = 38.0f - 10.0f * s.curliness;
  pony_a = V3(0.0f, 0.1f, skull_c.z() - skull_r.z() + 0.01f);
  pony_b = V3(0.0f, std::max<float>(s.hair_end_y, -0.45f), skull_c.z() - skull_r.z() - 0.06f);
  bun_c = V3(0.0f, 0.17f, skull_c.z() - skull_r.z() + 0.01f);
  bun_r = V3(0.075f, 0.065f, 0.06f);
}

float HeadModel::FaceFeatures(const V3& p, float d, int* material) const {
  const V3 m = Mirror(p);
  d = Smin(d, SdEllipsoid(p - jaw_c, jaw_r), 0.06f);
  d = Smin(d, SdEllipsoid(p - chin_c, chin_r), 0.04f);
  d = Smin(d, SdEllipsoid(m - cheek_c, cheek_r), 0.05f);
  d = Smin(d, SdEllipsoid(p - brow_c, brow_r), 0.035f);
  // Eye sockets, then lids (skin), which cover the top and bottom of each eyeball.
  d = Smax(d, -SdEllipsoid(m - socket_c, socket_r), 0.014f);
  const V3 me = m - eye_c[1];
  const float lid_sphere = me.norm() - (eye_r + 0.0028f);
  const float upper = Maxf(lid_sphere, eye_open_up - me.y() - 0.1f * me.x());
  const float lower = Maxf(lid_sphere, me.y() + eye_open_down);
  d = Smin(d, Minf(upper, lower), 0.004f);
  // Nose.
  float nose = SdTaperedCapsule(p, nose_a, nose_b, 0.012f, nose_bridge_r);
  nose = Smin(nose, SdSphere(p - nose_tip_c, nose_tip_r), 0.02f);
  nose = Smin(nose, SdSphere(m - alar_c, alar_r), 0.012f);
  nose = Smax(nose, -SdEllipsoid(m - nostril_c, nostril_r), 0.004f);
  d = Smin(d, nose, 0.02f);
  // Lips with the mouth line between them.
  float lips =
      Smin(SdEllipsoid(p - lip_up_c, lip_up_r), SdEllipsoid(p - lip_lo_c, lip_lo_r), 0.01f);
  lips = Smax(lips, -SdEllipsoid(p - mouth_c, mouth_r), 0.002f);
  const float with_lips = Smin(d, lips, 0.012f);
  if (material) *material = lips < d ? kMatLips : kMatSkin;
  return with_lips;
}

float HeadModel::Head(const V3& p, int* material) const {
  const V3 m = Mirror(p);
  float d = SdEllipsoid(p - skull_c, skull_r);
  // Neck, closed at y = -0.48 (inside the rendered cube).
  float neck = SdEllipticCylinder(p.x(), p.z() - neck_cz, neck_rx, neck_rz);
  neck = Maxf(neck, Maxf(-0.48f - p.y(), p.y() + 0.02f));
  d = Smin(d, neck, 0.06f);
  // Face features only matter near the front of the face (bounding box test).
  int mat = kMatSkin;
  const V3 q = p - V3(0.0f, -0.05f, 0.1f);
  const V3 box(0.22f, 0.24f, 0.23f);
  const float box_d = (q.cwiseAbs() - box).cwiseMax(0.0f).norm();
  if (box_d < d + 0.08f) d = FaceFeatures(p, d, material ? &mat : nullptr);
  // Ears.
  const float ear_box = SdSphere(m - ear_c, 0.11f);
  if (ear_box < d + 0.03f) {
    float ear = SdEllipsoid(m - ear_c, ear_r);
    ear = Smax(ear, -SdEllipsoid(m - concha_c, concha_r), 0.006f);
    d = Smin(d, ear, 0.015f);
  }
  // Eyeballs.
  const float eye = SdSphere(m - eye_c[1], eye_r);
  if (eye < d) {
    d = eye;
    mat = kMatEye;
  }
  if (material) *material = mat;
  return d;
}

float HeadModel::Hairline(float abs_theta, float x) const {
  // Control points (azimuth from the front, height): forehead, temple, above the ear, nape.
  const float fr = style_.fringe;
  const float jag = fr > 0.0f ? 0.012f * fr * std::sin(90.0f * x) : 0.0f;
  const float front = a::kHairlineFrontY - 0.105f * fr + jag;
  const float ta[] = {0.0f, 0.55f, 1.0f, 1.45f, 1.95f, 2.35f, 2.75f, 3.3f};
  const float ty[] = {front,
                      front + 0.01f + 0.03f * fr,
                      0.13f,
                      0.105f,
                      0.095f,
                      -0.04f,
                      static_cast<float>(a::kNapeY),
                      static_cast<float>(a::kNapeY)};
  for (int i = 0; i < 7; ++i) {
    if (abs_theta <= ta[i + 1]) {
      const float t = Smoothstep(ta[i], ta[i + 1], abs_theta);
      return ty[i] + (ty[i + 1] - ty[i]) * t;
    }
  }
  return ty[7];
}

float HeadModel::Hair(const V3& p) const {
  const V3 rel = p - skull_c;
  // Cap over the scalp, above the hairline. Far from it the plain ellipsoid is a valid bound (the
  // cuts below only add distance).
  float cap = SdEllipsoid(rel, skull_r + V3::Constant(hair_t));
  if (cap < 0.12f) {
    const float theta = std::fabs(std::atan2(p.x(), rel.z()));
    float hairline = Hairline(theta, p.x());
    // Hanging hair continues the cap over the sides and back (no groove where they meet).
    if (hanging) {
      hairline += (Minf(hairline, skull_c.y() - 0.08f) - hairline) * Smoothstep(0.9f, 1.3f, theta);
    }
    cap = Smax(cap, hairline - p.y(), 0.012f);
    if (style_.part_depth > 0.0f) {
      const float dx = (p.x() - style_.part_x) / 0.011f;
      const float w = Smoothstep(0.2f, 0.26f, p.y()) * Smoothstep(-0.2f, -0.05f, p.z());
      cap += style_.part_depth * std::exp(-dx * dx) * w;
    }
  }
  float hair = cap;
  if (hanging) {
    // Hair hanging straight down from the head, flaring with volume and curls, open in front of
    // the face (side curtains at |x| > 0.165).
    const float below = Maxf(0.0f, skull_c.y() - p.y());
    const float flare = below * (0.03f + 0.3f * hair_t + 0.15f * style_.curliness);
    // Same section as the cap at the skull's equator, so the two meet without a ledge.
    float hang = SdEllipticCylinder(p.x(), rel.z(), skull_r.x() + hair_t + flare,
                                    skull_r.z() + hair_t + 0.5f * flare);
    const float end =
        style_.hair_end_y +
        0.025f * (ValueNoise(V3(p.x() * 14.0f, 0.0f, p.z() * 14.0f), noise_seed_) - 0.5f);
    hang = Smax(hang, end - p.y(), 0.02f);
    hang = Maxf(hang, p.y() - skull_c.y());
    const float opening = Maxf(std::fabs(p.x()) - 0.165f, -0.03f - p.z());
    hang = Smax(hang, -opening, 0.012f);
    // The side curtains fall behind the shoulders below the chin.
    hang = Smax(hang, p.z() - 0.1f + 0.5f * Maxf(0.0f, -0.15f - p.y()), 0.02f);
    // Tangent to the cap at the skull's equator: a plain union leaves no seam.
    hair = Minf(hair, hang);
    // Hair falls over the ears.
    const V3 m(std::fabs(p.x()), p.y(), p.z());
    hair = Smin(hair, SdEllipsoid(m - ear_c, ear_r + V3(0.01f, 0.012f, 0.012f)), 0.06f);
  }
  if (style_.ponytail) {
    hair = Smin(hair, SdTaperedCapsule(p, pony_a, pony_b, pony_ra, pony_rb), 0.03f);
  }
  if (style_.bun) hair = Smin(hair, SdEllipsoid(p - bun_c, bun_r), 0.03f);
  // Curls: a displacement of the hair surface (far away the undisplaced value still bounds the
  // distance to within the amplitude). Straight hair gets its strands from the shading only.
  if (curl_amp > 0.0f) {
    if (hair < 0.05f) {
      hair += curl_amp * (2.0f * ValueNoise(p * curl_freq, noise_seed_ + 7u) - 1.0f);
    } else {
      hair -= curl_amp;
    }
  }
  return hair;
}

void HeadModel::HairCoords(const V3& p, float* across, float* along) const {
  if (style_.ponytail && (p - pony_a).dot(pony_b - pony_a) > 0.0f &&
      SdTaperedCapsule(p, pony_a, pony_b, pony_ra, pony_rb) < 0.02f) {
    const V3 axis = (pony_b - pony_a).normalized();
    const V3 r = p - pony_a;
    *along = r.dot(axis);
    const V3 radial = r - axis * *along;
    *across = 0.05f * std::atan2(radial.x(), radial.y() * axis.z() - radial.z() * axis.y());
  } else if (style_.bun && SdEllipsoid(p - bun_c, bun_r) < 0.02f) {
    const V3 r = p - bun_c;
    *along = 0.07f * std::atan2(r.y(), r.x());  // wound around the bun's axis
    *across = r.norm() + 0.3f * r.z();
  } else {
    // Meridians from the crown: across = arc length around the vertical axis through the parting,
    // along = height (strands run down the sides and the back).
    *across = 0.22f * std::atan2(p.x() - style_.part_x, p.z() - skull_c.z());
    *along = -p.y();
  }
  if (style_.curliness > 0.0f) {
    *across += 0.006f * style_.curliness *
               std::sin(*along * curl_freq * 2.2f +
                        6.0f * ValueNoise(p * (curl_freq * 0.5f), noise_seed_ + 11u));
  }
}

V3 HeadModel::HairFlow(const V3& p, const V3& n) const {
  V3 flow;
  if (style_.ponytail && (p - pony_a).dot(pony_b - pony_a) > 0.0f &&
      SdTaperedCapsule(p, pony_a, pony_b, pony_ra, pony_rb) < 0.02f) {
    flow = (pony_b - pony_a).normalized();
  } else if (style_.bun && SdEllipsoid(p - bun_c, bun_r) < 0.02f) {
    flow = V3(0.0f, 0.0f, 1.0f).cross(p - bun_c);
  } else {
    // Away from the crown at the parting, then down the back and sides.
    const V3 crown(style_.part_x, skull_c.y() + skull_r.y() + hair_t, skull_c.z());
    const float down = Smoothstep(skull_c.y() + 0.02f, skull_c.y() - 0.12f, p.y());
    flow = (p - crown).normalized() * (1.0f - down) + V3(0.0f, -1.0f, 0.0f) * down;
  }
  V3 t = flow - n * n.dot(flow);
  const float len = t.norm();
  if (len < 1e-6f) return n.unitOrthogonal();
  t /= len;
  if (style_.curliness > 0.0f) {
    // Curls: the strand direction swings back and forth along the strand.
    const V3 b = n.cross(t);
    const float angle = 1.1f * style_.curliness *
                        std::cos(-p.y() * curl_freq * 2.2f +
                                 6.0f * ValueNoise(p * (curl_freq * 0.5f), noise_seed_ + 11u));
    t = (t * std::cos(angle) + b * std::sin(angle)).normalized();
  }
  return t;
}

}  // namespace gh::teacher::internal
