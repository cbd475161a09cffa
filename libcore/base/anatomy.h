#pragma once
// The mean head shared by the procedural templates and the procedural teacher, in world units
// (EG3D frame: +y up, face toward +z, head centred near the origin; 1 mm = kWorldUnitsPerMm).
// Sizes are adult averages (head breadth ~155 mm, length ~195 mm, chin-to-crown ~200 mm in
// EG3D's FLAME scale). The teacher varies around these; the templates are built at them, so the
// face template and the teacher's heads agree to within the model's 40 mm offset clamp.
namespace gh::anatomy {

constexpr double kCrownY = 0.29;        // top of the skull
constexpr double kChinY = -0.25;        // bottom of the chin
constexpr double kSkullCentreY = 0.06;  // centre of the cranial ellipsoid
constexpr double kSkullCentreZ = -0.025;
constexpr double kSkullHalfWidth = 0.205;   // x radius of the cranium (at the temples/parietal)
constexpr double kSkullHalfHeight = 0.235;  // y radius of the cranium
constexpr double kSkullHalfDepth = 0.26;    // z radius of the cranium
constexpr double kForeheadZ = 0.235;        // most anterior point of the forehead
constexpr double kEyeY = 0.035;             // eye centre height
constexpr double kEyeX = 0.083;             // |x| of each eye centre (interpupillary ~62 mm)
constexpr double kEyeZ = 0.19;              // eyeball centre depth
constexpr double kEyeRadius = 0.032;        // eyeball radius (~12 mm)
constexpr double kNoseTipY = -0.065;
constexpr double kNoseTipZ = 0.3;
constexpr double kMouthY = -0.145;
constexpr double kMouthZ = 0.235;
constexpr double kEarX = 0.205;  // |x| of the ear centre
constexpr double kEarY = 0.01;
constexpr double kEarZ = -0.035;
constexpr double kEarHeight = 0.16;       // ~60 mm
constexpr double kHairlineFrontY = 0.19;  // hairline at the forehead
constexpr double kNapeY = -0.12;          // hairline at the back of the neck
constexpr double kNeckRadius = 0.145;     // neck half-width (~108 mm wide)
constexpr double kNeckCentreZ = -0.055;
constexpr double kNeckBottomY = -0.5;  // the neck leaves the rendered cube here

}  // namespace gh::anatomy
