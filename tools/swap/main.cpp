// swap: hairstyle transfer by swapping w_hair between seeds, the CFG factor, latent interpolation
// (libcore/stages/swap.h).
#include "stages/swap.h"
#include "tool_main.h"

int main(int argc, char** argv) { return gh::tool::Main<gh::stages::Swap>(argc, argv); }
