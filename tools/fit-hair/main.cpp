// fit-hair: deforms the hair template to one subject's capture (libcore/stages/fit_hair.h).
#include "stages/fit_hair.h"
#include "tool_main.h"

int main(int argc, char** argv) { return gh::tool::Main<gh::stages::FitHair>(argc, argv); }
