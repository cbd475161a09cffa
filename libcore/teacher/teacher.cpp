#include "teacher/teacher.h"

#include <algorithm>
#include <cmath>
#include <unordered_map>

#include "base/error.h"
#include "teacher/sdf_model.h"

namespace gh::teacher {

using internal::Clampf;
using internal::DistanceGrid;
using internal::HeadModel;
using internal::Smoothstep;
using internal::V3;
using internal::ValueNoise;

namespace {
constexpr int kGridCells = 128;  // baked grid over [-0.5, 0.5]^3 (7.8 mm world cells / 2.9 mm)
constexpr int kGridCoarse = 8;   // exact values on every 8th node, then near the surface
constexpr float kBoxLo = -0.5f;
constexpr float kBoxSize = 1.0f;

struct Light {
  V3 dir;
  V3 colour;
};
// World-fixed lights (the teacher is 3D-consistent): key from the upper front right, fill from the
// left, and a back light so that back views are lit too.
const Light kLights[3] = {
    {V3(0.35f, 0.7f, 0.6f).normalized(), V3(0.78f, 0.76f, 0.72f)},
    {V3(-0.65f, 0.2f, 0.45f).normalized(), V3(0.25f, 0.26f, 0.28f)},
    {V3(0.1f, 0.45f, -0.9f).normalized(), V3(0.36f, 0.36f, 0.36f)},
};

struct RaySample {
  int material = kMatNone;
  float depth = 0.0f;
  V3 rgb = V3::Ones();
};

}  // namespace

struct ProceduralTeacher::Impl {
  explicit Impl(const TeacherStyle& s)
      : model(s),
        grid(internal::BakeGrid([this](const V3& p) { return model.Total(p); }, kGridCells,
                                kGridCoarse, kBoxLo, kBoxSize)) {}

  HeadModel model;
  DistanceGrid grid;

  // Sphere tracing: the baked grid down to one cell from the surface, then the exact SDF. Returns
  // the hit distance along the ray and the material there.
  bool Trace(const V3& o, const V3& d, float eps_per_t, float* t_hit, int* material) const {
    float t0 = 0.0f, t1 = 1e30f;
    for (int a = 0; a < 3; ++a) {
      const float inv = 1.0f / (std::fabs(d[a]) > 1e-12f ? d[a] : 1e-12f);
      float ta = (kBoxLo - o[a]) * inv, tb = (kBoxLo + kBoxSize - o[a]) * inv;
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
    }
    if (t0 >= t1) return false;
    const float switch_d = grid.h;
    float t = t0;
    int backsteps = 0;
    for (int it = 0; it < 400 && t < t1; ++it) {
      const V3 p = o + d * t;
      const float g = grid.Sample(p);
      if (g > switch_d) {
        t += 0.9f * g - 0.2f * grid.h;
        continue;
      }
      const float e = model.Total(p, material);
      const float eps = std::max(1e-4f, eps_per_t * t);
      if (e < eps) {
        if (e < -eps && backsteps < 3) {  // overshot (the SDFs are bounds): step back out
          t += e;
          ++backsteps;
          continue;
        }
        *t_hit = t;
        return true;
      }
      t += std::max(0.75f * e, 0.5f * eps);
    }
    return false;
  }

  // Gradient of the surface that was hit (hair or head alone: half the cost of the union).
  V3 Normal(const V3& p, int material) const {
    const float h = 0.0007f;
    const V3 k[4] = {V3(1, -1, -1), V3(-1, -1, 1), V3(-1, 1, -1), V3(1, 1, 1)};
    V3 n = V3::Zero();
    for (const V3& kk : k) {
      const V3 q = p + kk * h;
      n += kk * (material == kMatHair ? model.Hair(q) : model.Head(q));
    }
    const float len = n.norm();
    return len > 1e-12f ? V3(n / len) : V3(0, 0, 1);
  }

  // Ambient occlusion from two distance probes along the normal: the near one exact, the far one
  // from the grid (smooth enough four cells away from the surface).
  float Occlusion(const V3& p, const V3& n) const {
    const float h0 = 0.012f, h1 = 0.035f;
    float occ = Clampf((h0 - model.Total(p + n * h0)) / h0, 0.0f, 1.0f);
    occ += Clampf((h1 - grid.Sample(p + n * h1)) / h1, 0.0f, 1.0f);
    return 1.0f - 0.3f * occ;
  }

  V3 Shade(const V3& p, const V3& n, const V3& to_eye, int material, float footprint) const;
  RaySample Sample(const V3& o, const V3& d, float eps_per_t, float footprint_per_t,
                   bool shade) const;
};

V3 ProceduralTeacher::Impl::Shade(const V3& p, const V3& n_geom, const V3& to_eye, int material,
                                  float footprint) const {
  const TeacherStyle& s = model.style();
  const uint32_t seed = model.noise_seed();
  auto rgb = [](const std::array<double, 3>& c) { return V3(c[0], c[1], c[2]); };
  // Detail of frequency f (cycles per world unit) fades out when a pixel covers half a cycle.
  auto lod = [footprint](float f) { return Clampf(1.6f - 2.2f * footprint * f, 0.0f, 1.0f); };
  const float ao = Occlusion(p, n_geom);
  const float ambient = (0.3f + 0.1f * n_geom.y()) * ao;
  const V3 m(std::fabs(p.x()), p.y(), p.z());
  V3 albedo;
  V3 colour;
  if (material == kMatHair) {
    const V3 t = model.HairFlow(p, n_geom);
    float across = 0.0f, along = 0.0f;
    model.HairCoords(p, &across, &along);
    auto strands = [&](float across_f, float along_f, uint32_t k) {
      return ValueNoise(V3(across * across_f, along * along_f, 0.37f * k), seed + k) - 0.5f;
    };
    const float s1 = strands(140.0f, 5.0f, 21u), s2 = strands(420.0f, 8.0f, 22u);
    const float clump = strands(26.0f, 2.5f, 23u);
    const float strand = 0.9f * lod(140.0f) * s1 + 0.8f * lod(420.0f) * s2;
    // Strands as bumps: the normal tilts across the strand direction.
    const V3 n = (n_geom + n_geom.cross(t) * (0.5f * strand)).normalized();
    albedo = rgb(s.hair_rgb) * (1.0f + strand) * (0.85f + 0.5f * clump);
    colour = albedo * ambient;
    for (const Light& light : kLights) {
      const float tl = t.dot(light.dir);
      const float kk = std::sqrt(std::max(0.0f, 1.0f - tl * tl));
      const float nl = std::max(0.0f, n.dot(light.dir));
      colour += albedo.cwiseProduct(light.colour) * (ao * nl * (0.55f + 0.45f * kk));
      // Kajiya-Kay highlights: a white primary and a tinted secondary, shifted along the normal.
      const V3 hv = (light.dir + to_eye).normalized();
      const V3 t1 = (t + n * (0.12f + 0.25f * s1)).normalized();
      const V3 t2 = (t - n * (0.18f + 0.2f * s1)).normalized();
      const float th1 = t1.dot(hv), th2 = t2.dot(hv);
      const float spec1 = std::pow(std::sqrt(std::max(0.0f, 1.0f - th1 * th1)), 110.0f);
      const float spec2 = std::pow(std::sqrt(std::max(0.0f, 1.0f - th2 * th2)), 30.0f);
      const float vis = Smoothstep(-0.1f, 0.3f, n.dot(light.dir)) * ao * (0.6f + strand);
      colour += light.colour * (0.22f * spec1 * vis);
      colour += albedo.cwiseProduct(light.colour) * (0.5f * spec2 * vis);
    }
    return colour.cwiseMax(0.0f).cwiseMin(1.0f);
  }
  const V3& n = n_geom;
  float shininess = 30.0f, spec_strength = 0.06f;
  if (material == kMatEye) {
    const V3 v = (m - model.eye_c[1]).normalized();
    const float angle = std::acos(Clampf(v.z(), -1.0f, 1.0f));
    const float iris_r = 0.5f, pupil_r = 0.19f;
    if (angle < pupil_r) {
      albedo = V3(0.02f, 0.02f, 0.025f);
    } else if (angle < iris_r) {
      const float az = std::atan2(v.y(), v.x());
      const float fibres = ValueNoise(V3(az * 9.0f, angle * 14.0f, 0.0f), seed + 31u);
      const float limbus = Smoothstep(iris_r - 0.12f, iris_r, angle);
      albedo = rgb(s.eye_rgb) * (0.65f + 0.7f * fibres) * (1.0f - 0.55f * limbus);
    } else {
      albedo = V3(0.9f, 0.87f, 0.84f) * (1.0f - 0.15f * Smoothstep(0.9f, 1.4f, angle));
    }
    shininess = 250.0f;
    spec_strength = 0.55f;
  } else if (material == kMatLips) {
    const float lines = ValueNoise(V3(p.x() * 380.0f, p.y() * 50.0f, p.z() * 50.0f), seed + 41u);
    albedo = rgb(s.lip_rgb) * (0.88f + 0.22f * lod(380.0f) * lines);
    shininess = 45.0f;
    spec_strength = 0.12f;
  } else {
    albedo = rgb(s.skin_rgb);
    const float mottle = 0.07f * (ValueNoise(p * 70.0f, seed + 51u) - 0.5f) +
                         0.05f * lod(260.0f) * (ValueNoise(p * 260.0f, seed + 52u) - 0.5f);
    albedo *= 1.0f + mottle;
    // Flushed cheeks, nose tip and ears.
    auto blob = [](const V3& q, const V3& c, float r) {
      return std::exp(-(q - c).squaredNorm() / (r * r));
    };
    const float red = 0.16f * blob(m, V3(0.085f, -0.045f, 0.18f), 0.045f) +
                      0.1f * blob(p, V3(0.0f, -0.065f, 0.29f), 0.03f) +
                      0.1f * blob(m, V3(0.225f, 0.01f, -0.035f), 0.05f);
    albedo = albedo.cwiseProduct(V3(1.0f + 0.25f * red, 1.0f - 0.28f * red, 1.0f - 0.22f * red));
    // Eyebrows: arched bands above the eyes, with hairs along x.
    if (m.x() > 0.015f && m.x() < 0.15f && p.z() > 0.12f && p.y() > 0.05f && p.y() < 0.13f) {
      const float u = (m.x() - 0.02f) / 0.12f;
      const float yb = model.eye_c[1].y() + 0.047f + 0.013f * std::sin(3.1416f * Clampf(u, 0, 1));
      const float th =
          (0.0075f + 0.0025f * Clampf(static_cast<float>(s.masculinity), -1.5f, 1.5f)) *
          (1.0f - 0.5f * Smoothstep(0.5f, 1.0f, u));
      float bm = 1.0f - Smoothstep(0.6f, 1.0f, std::fabs(p.y() - yb) / th);
      bm *= Smoothstep(0.0f, 0.12f, u) * (1.0f - Smoothstep(0.88f, 1.0f, u));
      const float hairs = ValueNoise(
          V3(m.x() * 70.0f, (p.y() - 0.3f * m.x()) * 700.0f, p.z() * 700.0f), seed + 61u);
      bm *= 0.65f + 0.6f * lod(700.0f) * (hairs - 0.5f) + 0.2f;
      albedo = albedo + (rgb(s.brow_rgb) - albedo) * Clampf(bm, 0.0f, 1.0f);
    }
    // Lashes along the upper lid margin.
    const V3 e = m - model.eye_c[1];
    if (e.norm() < model.eye_r + 0.006f) {
      const float lid_y = model.eye_open_up - 0.1f * e.x();
      const float lash = 1.0f - Smoothstep(0.0f, 0.004f, std::fabs(e.y() - lid_y - 0.0015f));
      albedo *= 1.0f - 0.75f * lash;
    }
  }
  colour = albedo * ambient;
  for (const Light& light : kLights) {
    const float nl = std::max(0.0f, n.dot(light.dir));
    colour += albedo.cwiseProduct(light.colour) * (nl * ao);
    const V3 hv = (light.dir + to_eye).normalized();
    const float spec = std::pow(std::max(0.0f, n.dot(hv)), shininess);
    colour += light.colour * (spec_strength * spec * (nl > 0.0f ? ao : 0.0f));
  }
  return colour.cwiseMax(0.0f).cwiseMin(1.0f);
}

RaySample ProceduralTeacher::Impl::Sample(const V3& o, const V3& d, float eps_per_t,
                                          float footprint_per_t, bool shade) const {
  RaySample out;
  float t = 0.0f;
  int material = kMatNone;
  if (!Trace(o, d, eps_per_t, &t, &material)) return out;
  const V3 p = o + d * t;
  out.material = material;
  out.depth = t;
  if (shade) out.rgb = Shade(p, Normal(p, material), -d, material, footprint_per_t * t);
  return out;
}

ProceduralTeacher::ProceduralTeacher(const std::vector<double>& z)
    : ProceduralTeacher(StyleFromLatent(z)) {}

ProceduralTeacher::ProceduralTeacher(const TeacherStyle& style)
    : impl_(std::make_shared<const Impl>(style)) {}

const TeacherStyle& ProceduralTeacher::style() const { return impl_->model.style(); }

double ProceduralTeacher::Distance(const Eigen::Vector3d& p) const {
  return impl_->model.Total(p.cast<float>());
}
double ProceduralTeacher::HeadDistance(const Eigen::Vector3d& p) const {
  return impl_->model.Head(p.cast<float>());
}
int ProceduralTeacher::MaterialAt(const Eigen::Vector3d& p) const {
  int material = kMatNone;
  impl_->model.Total(p.cast<float>(), &material);
  return material;
}

TeacherRender ProceduralTeacher::Render(const Camera& camera, int width, int height) const {
  return Render(camera, width, height, TeacherRenderSettings{});
}

TeacherRender ProceduralTeacher::Render(const Camera& camera, int width, int height,
                                        const TeacherRenderSettings& settings) const {
  if (width <= 0 || height <= 0) throw Error("ProceduralTeacher::Render: empty image size");
  const Impl& impl = *impl_;
  const Eigen::Matrix3d k = camera.PixelK(width, height);
  const Eigen::Matrix3f rot = camera.world_from_cam.block<3, 3>(0, 0).cast<float>();
  const V3 origin = camera.CentreInWorld().cast<float>();
  const float fx = k(0, 0), fy = k(1, 1), cx = k(0, 2), cy = k(1, 2);
  const float footprint_per_t = 1.0f / std::sqrt(fx * fy);
  const float eps_per_t = 0.25f * footprint_per_t;
  // Pixel centres at (j + 0.5, i + 0.5) (conventions.md).
  auto sample = [&](float px, float py) {
    const V3 d = (rot * V3((px - cx) / fx, (py - cy) / fy, 1.0f)).normalized();
    return impl.Sample(origin, d, eps_per_t, footprint_per_t, settings.shade);
  };
  const size_t num = static_cast<size_t>(width) * height;
  std::vector<RaySample> centre(num);
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < height; ++i) {
    for (int j = 0; j < width; ++j)
      centre[static_cast<size_t>(i) * width + j] = sample(j + 0.5f, i + 0.5f);
  }
  TeacherRender out;
  out.rgb = Image(width, height, 3, 1.0f);
  out.mask = LabelImage(width, height, 0);
  out.seg = LabelImage(width, height, 0);
  // Rotated-grid offsets of the extra antialiasing rays.
  const float offsets[4][2] = {
      {-0.125f, -0.375f}, {0.375f, -0.125f}, {0.125f, 0.375f}, {-0.375f, 0.125f}};
#pragma omp parallel for schedule(dynamic, 1)
  for (int i = 0; i < height; ++i) {
    for (int j = 0; j < width; ++j) {
      const RaySample& c = centre[static_cast<size_t>(i) * width + j];
      bool edge = false;
      if (settings.antialias) {
        for (int di = -1; di <= 1 && !edge; ++di) {
          for (int dj = -1; dj <= 1 && !edge; ++dj) {
            const int ni = i + di, nj = j + dj;
            if (ni < 0 || nj < 0 || ni >= height || nj >= width) continue;
            const RaySample& o = centre[static_cast<size_t>(ni) * width + nj];
            if (o.material != c.material) edge = true;
            if (o.material != kMatNone && c.material != kMatNone &&
                std::fabs(o.depth - c.depth) > 0.02f)
              edge = true;
          }
        }
      }
      int counts[3] = {0, 0, 0};
      V3 rgb = c.rgb;
      counts[SegLabelOf(c.material)]++;
      int total = 1;
      if (edge) {
        for (const auto& off : offsets) {
          const RaySample s = sample(j + 0.5f + off[0], i + 0.5f + off[1]);
          rgb += s.rgb;
          counts[SegLabelOf(s.material)]++;
          ++total;
        }
        rgb /= static_cast<float>(total);
      }
      const int covered = counts[1] + counts[2];
      for (int ch = 0; ch < 3; ++ch) out.rgb.at(i, j, ch) = rgb[ch];
      out.mask.at(i, j) = static_cast<uint8_t>(std::lround(255.0 * covered / total));
      // The label of a pixel is its majority; a pixel is labelled exactly when its mask >= 128.
      if (2 * covered > total) {
        uint8_t label;
        if (counts[1] != counts[2]) {
          label = counts[2] > counts[1] ? 2 : 1;
        } else {
          label = c.material != kMatNone ? SegLabelOf(c.material) : 2;
        }
        out.seg.at(i, j) = label;
      }
    }
  }
  return out;
}

TriMesh ProceduralTeacher::HeadMesh(int resolution) const {
  if (resolution < 16) throw Error("ProceduralTeacher::HeadMesh: resolution below 16");
  const int n = (resolution + kGridCoarse - 1) / kGridCoarse * kGridCoarse;
  const HeadModel& model = impl_->model;
  const DistanceGrid grid = internal::BakeGrid([&model](const V3& p) { return model.Head(p); }, n,
                                               kGridCoarse, kBoxLo, kBoxSize);
  return MarchingTetrahedra(grid.values, n, Eigen::Vector3d::Constant(kBoxLo), grid.h);
}

TriMesh MarchingTetrahedra(const std::vector<float>& values, int n, const Eigen::Vector3d& origin,
                           double spacing) {
  const int nn = n + 1;
  if (n < 1 || values.size() != static_cast<size_t>(nn) * nn * nn) {
    throw Error("MarchingTetrahedra: values do not match the grid size");
  }
  auto node = [nn](int i, int j, int k) { return (static_cast<int64_t>(k) * nn + j) * nn + i; };
  auto position = [&](int64_t id) {
    const int64_t i = id % nn, j = (id / nn) % nn, k = id / (static_cast<int64_t>(nn) * nn);
    return Eigen::Vector3d(origin.x() + spacing * i, origin.y() + spacing * j,
                           origin.z() + spacing * k);
  };
  std::unordered_map<uint64_t, int> edge_vertex;
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> faces;
  auto edge = [&](int64_t a, int64_t b) {
    if (a > b) std::swap(a, b);
    const uint64_t key = static_cast<uint64_t>(a) * static_cast<uint64_t>(nn) * nn * nn + b;
    auto it = edge_vertex.find(key);
    if (it != edge_vertex.end()) return it->second;
    const double va = values[a], vb = values[b];
    double t = va / (va - vb);
    t = std::min(0.98, std::max(0.02, t));  // keeps triangles away from zero area
    vertices.push_back(position(a) + t * (position(b) - position(a)));
    const int index = static_cast<int>(vertices.size()) - 1;
    edge_vertex.emplace(key, index);
    return index;
  };
  // Triangle oriented so that its normal points from `inside` towards `outside`.
  auto emit = [&](int v0, int v1, int v2, const Eigen::Vector3d& inside,
                  const Eigen::Vector3d& outside) {
    const Eigen::Vector3d nrm = (vertices[v1] - vertices[v0]).cross(vertices[v2] - vertices[v0]);
    if (nrm.dot(outside - inside) < 0) std::swap(v1, v2);
    faces.emplace_back(v0, v1, v2);
  };
  // Six tetrahedra per cube along its main diagonal (Freudenthal), consistent between cubes.
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (int k = 0; k < n; ++k) {
    for (int j = 0; j < n; ++j) {
      for (int i = 0; i < n; ++i) {
        int64_t corner[8];
        int inside_count = 0;
        for (int c = 0; c < 8; ++c) {
          corner[c] = node(i + (c & 1), j + (c >> 1 & 1), k + (c >> 2 & 1));
          inside_count += values[corner[c]] < 0.0f;
        }
        if (inside_count == 0 || inside_count == 8) continue;
        for (const auto& perm : perms) {
          const int c1 = 1 << perm[0], c2 = c1 | (1 << perm[1]);
          const int64_t tet[4] = {corner[0], corner[c1], corner[c2], corner[7]};
          std::vector<int64_t> in, out;
          for (int64_t v : tet) (values[v] < 0.0f ? in : out).push_back(v);
          if (in.empty() || out.empty()) continue;
          Eigen::Vector3d cin = Eigen::Vector3d::Zero(), cout = Eigen::Vector3d::Zero();
          for (int64_t v : in) cin += position(v) / static_cast<double>(in.size());
          for (int64_t v : out) cout += position(v) / static_cast<double>(out.size());
          if (in.size() == 1 || out.size() == 1) {
            const std::vector<int64_t>& lone = in.size() == 1 ? in : out;
            const std::vector<int64_t>& rest = in.size() == 1 ? out : in;
            emit(edge(lone[0], rest[0]), edge(lone[0], rest[1]), edge(lone[0], rest[2]), cin, cout);
          } else {
            const int q0 = edge(in[0], out[0]), q1 = edge(in[0], out[1]);
            const int q2 = edge(in[1], out[1]), q3 = edge(in[1], out[0]);
            emit(q0, q1, q2, cin, cout);
            emit(q0, q2, q3, cin, cout);
          }
        }
      }
    }
  }
  TriMesh mesh;
  mesh.vertices.resize(static_cast<Eigen::Index>(vertices.size()), 3);
  for (size_t v = 0; v < vertices.size(); ++v) mesh.vertices.row(v) = vertices[v].transpose();
  mesh.faces.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (size_t f = 0; f < faces.size(); ++f) mesh.faces.row(f) = faces[f].transpose();
  return mesh;
}

}  // namespace gh::teacher
