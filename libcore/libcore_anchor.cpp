// libcore.so is assembled from the module archives; this file gives the target one source of its
// own.
#include "base/version.h"
extern "C" const char* gh_libcore_version() { return GH_VERSION; }
