// tinyobjloader compiled from its header with the fuzz targets' instrumentation (Debian's
// shared library is not instrumented, so a bug inside it would go unseen by the sanitizers and
// its branches would give libFuzzer no coverage).
#define TINYOBJLOADER_IMPLEMENTATION
#include <tiny_obj_loader.h>
