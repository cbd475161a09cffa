// build-pca: PCA blend shapes of all fitted hair meshes (libcore/stages/build_pca.h).
#include "stages/build_pca.h"
#include "tool_main.h"

int main(int argc, char** argv) { return gh::tool::Main<gh::stages::BuildPca>(argc, argv); }
