// make-dataset: not built yet; exits 2 with a clear message.
#include "tool_main.h"

int main(int argc, char** argv) {
  gh::SetCommandLine(argc, argv);
  return gh::tool::NotAvailable("make-dataset", "this stage has not landed");
}
