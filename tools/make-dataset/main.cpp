// make-dataset: the data sets of 3dgh-cpp, one subcommand per stage (libcore/stages/).
//   templates  the face and hair template meshes
//   capture    synthetic studio captures for fit-hair (procedural teacher)
//   teacher    the GAN's training set in the EG3D layout, optionally in shards
//   merge      joins teacher shards into one dataset
//   import     validates and converts renders made elsewhere (e.g. PanoHead with known seeds)
#include "stages/capture.h"
#include "stages/import.h"
#include "stages/merge.h"
#include "stages/teacher.h"
#include "stages/templates.h"
#include "tool_main.h"

int main(int argc, char** argv) {
  using namespace gh::stages;
  return gh::tool::MainWithSubcommands<Templates, Capture, Teacher, Merge, Import>(
      "make-dataset", "make-dataset: templates, studio captures and the GAN's training set", argc,
      argv);
}
