#pragma once
// Shaded previews of the templates: Lambert shading under a head light (a light at the camera),
// multiplied by a UV checker looked up through the per-corner UVs.
#include "base/image.h"
#include "base/mesh.h"

namespace gh::templates {

// Rows: face, hair, both together; columns: front, side (yaw 90, the subject's left), back.
// Each cell is view_res x view_res pixels, from an orbit camera that frames [-0.5, 0.5]^3.
Image RenderTemplatePreview(const TriMesh& face, const TriMesh& hair, int view_res);

}  // namespace gh::templates
