#pragma once
// The checks and the manifest entry of a template mesh (conventions.md, "Templates").
#include <string>

#include "base/fileio.h"
#include "base/mesh.h"

namespace gh::templates {

// Checks `mesh` against the template conventions (one manifold component, a disc, no degenerate
// faces, UVs inside [0,1]^2 without flips or overlaps; gh::Error naming `name` otherwise) and
// describes it for the templates manifest: sizes, topology hash, bounding box, UV coverage at
// `texture_res`, UV distortion; the face also its front region's texel density ratio.
Json DescribeTemplate(const std::string& name, const std::string& file, const TriMesh& mesh,
                      int texture_res);

}  // namespace gh::templates
