// train: the 3DGH GAN on a teacher dataset (libcore/stages/train.h).
//   train --data DIR --templates DIR --pca DIR --out RUN [--profile quick|cpu|paper] [--resume]
// A profile is a config file (configs/train/<name>.json); --config FILE is merged over it and
// flags given on the command line win over both.
#include "stages/train.h"
#include "tool_main.h"

int main(int argc, char** argv) { return gh::tool::Main<gh::stages::Train>(argc, argv); }
