// render: multi-view and 360-degree renders of generated heads, segmentation, depth, hair-mesh
// normals, .ply / OBJ exports, and evaluation metrics (libcore/stages/render.h).
#include "stages/render.h"
#include "tool_main.h"

int main(int argc, char** argv) { return gh::tool::Main<gh::stages::Render>(argc, argv); }
