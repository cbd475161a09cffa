#pragma once
// The procedural template meshes of the face (head without hair) and the hair shell, in world
// units in the EG3D frame, with UV layouts. Built from the implicit shapes of implicit_head.h
// around the mean head of base/anatomy.h; deterministic (the same mesh, bit for bit, on every
// call).
#include <string>

#include "base/mesh.h"

namespace gh::templates {

// The head with neck, ears, nose, eye sockets, lips and chin; closed at the crown, open at the
// neck cut y = anatomy::kNeckBottomY (one border loop: a disc). The UV layout is one ARAP chart cut
// up the back of the neck and head along the midline.
TriMesh MakeFaceTemplate();

// A shell a few mm outside the scalp, from the hairline (anatomy::kHairlineFrontY at the forehead,
// above the ears at the sides) over the crown, and a curtain behind the neck down to
// kHairCurtainBottomY at the back: one component with disc topology, UVs from one ARAP chart.
TriMesh MakeHairTemplate();
constexpr double kHairCurtainBottomY = -0.35;  // world units, lowest point of the curtain

// Target edge lengths (world units) of the isotropic remeshing.
constexpr double kFaceEdgeLength = 0.0118;
constexpr double kHairEdgeLength = 0.0115;
// Radial inflation of the face front (1 + gain at the nose, fading over ~45 degrees) applied to
// the copy of the mesh that ARAP flattens: the face front gets more texels.
constexpr double kFaceUvGain = 1.3;

}  // namespace gh::templates
