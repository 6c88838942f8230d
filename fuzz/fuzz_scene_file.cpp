// libFuzzer target: loadSceneFile on arbitrary bytes, written as scene.json next to the small
// OBJ files the seed scenes name (box.obj, plane.obj, ... from scenes/), so inputs reach the
// mesh, material, animation and deformation code and not only the JSON syntax. A loaded scene
// is also animated to its first and last frame, as a render would. Any razor::Error is the
// loader doing its job; anything else escaping, a crash, a sanitizer report, a hang or a
// runaway allocation is a finding.
#include <cstddef>
#include <cstdint>
#include <filesystem>

#include "fuzz/fuzz_common.h"
#include "razor/core/error.h"
#include "razor/scene/scene_file.h"

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  namespace fs = std::filesystem;
  std::error_code ec;
  for (const char* scene : {"anim", "cornell", "plane_under_light"})
    for (const auto& entry : fs::directory_iterator(fs::path(RAZOR_SOURCE_DIR) / "scenes" / scene, ec))
      if (entry.path().extension() == ".obj")
        fs::copy_file(entry.path(), razor::fuzz::scratchDirectory() / entry.path().filename(),
                      fs::copy_options::overwrite_existing, ec);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = razor::fuzz::writeInput("scene.json", data, size);
  try {
    razor::Scene scene = razor::loadSceneFile(path);
    scene.animate(float(scene.frameCount - 1));
    scene.animate(0);
  } catch (const razor::Error&) {
  }
  return 0;
}
