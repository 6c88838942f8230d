// The frame's effect set, derived from what the scene contains (lights, materials, camera,
// settings) and what the settings switch off: the renderer runs only these, and statistics
// count rays per type, so a scene without area lights provably casts no area-light rays.
#pragma once

#include <string>
#include <vector>

#include "razor/scene/scene.h"

namespace razor {

struct EffectSet {
  bool softShadows = false;       // quad area lights
  bool hardShadows = false;       // point lights
  bool ambientOcclusion = false;  // a sky (background radiance) lights the scene
  bool mirror = false;            // mirror materials
  bool glossy = false;            // Schlick materials
  bool textures = false;
  bool bump = false;
  bool displacement = false;
  bool depthOfField = false;

  static EffectSet fromScene(const Scene& scene);  // throws razor::Error for unknown names
  bool anyShadows() const { return softShadows || hardShadows; }
  std::string describe() const;  // "soft_shadows mirror ..."
};

// Whether a light adds anything: positive radiance over a positive area, positive intensity.
// Lights that do not are skipped (no shadow rays) and turn no effect on.
bool lightEmits(const QuadLight& light);
bool lightEmits(const PointLight& light);

// The effect names the scene file's render.effects may switch.
inline constexpr const char* kEffectNames[] = {"soft_shadows", "hard_shadows", "ambient_occlusion",
                                               "mirror",       "glossy",       "textures",
                                               "bump",         "displacement", "depth_of_field"};

}  // namespace razor
