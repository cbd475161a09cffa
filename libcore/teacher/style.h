#pragma once
// The procedural teacher's style: every shape, colour and hairstyle parameter of one subject,
// a deterministic function of its 512-d latent z (numpy RandomState(seed).randn(512)).
//
// A latent "masculinity" factor g = z[0] drives both the face (jaw width, brow ridge, chin) and the
// distribution of hair length, as gender does in real portrait data; see HairFaceCorrelation().
#include <array>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <vector>

namespace gh::teacher {

struct TeacherStyle {
  // Latent factors.
  double masculinity = 0.0;  // g = z[0], N(0, 1); > 0 wider jaw, heavier brow, shorter hair
  // Head and face shape (world units unless noted; the mean head is base/anatomy.h).
  double skull_scale_x = 1.0;    // factor on the cranium half-width
  double skull_scale_y = 1.0;    // factor on the cranium half-height
  double skull_scale_z = 1.0;    // factor on the cranium half-depth
  double jaw_half_width = 0.15;  // world units, half-width of the jaw at the gonial angles
  double chin_width = 0.05;      // world units, half-width of the chin
  double brow_ridge = 0.03;      // world units, forward protrusion scale of the brow ridge
  double cheek_fullness = 1.0;   // factor on the cheek volumes
  double nose_length = 1.0;      // factor on the nose's forward projection
  double nose_width = 1.0;       // factor on the alar (nostril wing) width
  double eye_scale = 1.0;        // factor on the eye opening
  double lip_fullness = 1.0;     // factor on the lip thickness
  double ear_scale = 1.0;        // factor on the ear size
  double neck_scale = 1.0;       // factor on the neck radius
  // Colours, linear RGB in [0, 1].
  std::array<double, 3> skin_rgb{0.8, 0.6, 0.5};
  std::array<double, 3> eye_rgb{0.3, 0.2, 0.1};  // iris
  std::array<double, 3> lip_rgb{0.7, 0.35, 0.35};
  std::array<double, 3> brow_rgb{0.2, 0.15, 0.1};
  std::array<double, 3> hair_rgb{0.2, 0.15, 0.1};
  // Hairstyle.
  double hair_length = 0.5;   // 0 = buzz cut ... 1 = below the shoulders (monotone in hair_end_y)
  double hair_end_y = -0.1;   // world units, lowest point of the hair at the back
  double hair_volume = 0.03;  // world units, thickness of the hair over the scalp
  double fringe = 0.0;        // 0 = forehead free ... 1 = fringe down to the brows
  double part_x = 0.0;        // world units, x of the parting line (0 = centre part)
  double part_depth = 0.0;    // world units, depth of the parting groove
  double curliness = 0.0;     // 0 = straight ... 1 = tight curls
  bool ponytail = false;      // hair gathered into a ponytail at the back
  bool bun = false;           // hair gathered into a bun at the back of the crown
};

NLOHMANN_DEFINE_TYPE_NON_INTRUSIVE_WITH_DEFAULT(
    TeacherStyle, masculinity, skull_scale_x, skull_scale_y, skull_scale_z, jaw_half_width,
    chin_width, brow_ridge, cheek_fullness, nose_length, nose_width, eye_scale, lip_fullness,
    ear_scale, neck_scale, skin_rgb, eye_rgb, lip_rgb, brow_rgb, hair_rgb, hair_length, hair_end_y,
    hair_volume, fringe, part_x, part_depth, curliness, ponytail, bun)

// The latent dimensions the style reads: z[0 .. kStyleLatentDims). A student that reads more of z
// only sees noise in the rest (TeacherStyle.ReadsExactlyTheFirstStyleLatentDims holds this).
constexpr int kStyleLatentDims = 27;

// The style of latent z (needs at least 64 dimensions; reads the first kStyleLatentDims).
TeacherStyle StyleFromLatent(const std::vector<double>& z);

// Pearson correlations over the styles of seeds [first_seed, first_seed + count): hair length
// against jaw width, brow ridge and the masculinity factor. Style parameters only, no rendering.
struct HairFaceCorrelation {
  int count = 0;
  double length_vs_jaw = 0.0;
  double length_vs_brow = 0.0;
  double length_vs_masculinity = 0.0;
};
HairFaceCorrelation MeasureHairFaceCorrelation(uint32_t first_seed, int count);

double PearsonCorrelation(const std::vector<double>& a, const std::vector<double>& b);

}  // namespace gh::teacher
