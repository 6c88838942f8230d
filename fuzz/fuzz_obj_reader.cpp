// libFuzzer target: readObj on arbitrary bytes. Any razor::Error is the parser doing its job
// (a clear message naming the file and line); anything else escaping, a crash, a sanitizer
// report, a hang or a runaway allocation is a finding.
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_common.h"
#include "razor/core/error.h"
#include "razor/scene/obj_reader.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = razor::fuzz::writeInput("input.obj", data, size);
  try {
    // The scheme only labels the mesh; alternate it so both paths through finalize() run.
    const razor::SubdivisionScheme scheme =
        size % 2 ? razor::SubdivisionScheme::CatmullClark : razor::SubdivisionScheme::Bilinear;
    razor::Mesh mesh = razor::readObj(path, scheme, "fuzz");
    mesh.refresh();
  } catch (const razor::Error&) {
  }
  return 0;
}
