#include "razor/scene/effects.h"

#include "razor/core/error.h"

namespace razor {

namespace {
bool* effectFlag(EffectSet& e, const std::string& name) {
  if (name == "soft_shadows") return &e.softShadows;
  if (name == "hard_shadows") return &e.hardShadows;
  if (name == "ambient_occlusion") return &e.ambientOcclusion;
  if (name == "mirror") return &e.mirror;
  if (name == "glossy") return &e.glossy;
  if (name == "textures") return &e.textures;
  if (name == "bump") return &e.bump;
  if (name == "displacement") return &e.displacement;
  if (name == "depth_of_field") return &e.depthOfField;
  return nullptr;
}

// Materials of meshes that some node instances: only these can reach a shading point.
std::vector<bool> materialsInUse(const Scene& scene) {
  std::vector<bool> used(scene.materials.size(), false);
  for (const SceneNode& n : scene.nodes) {
    if (n.mesh < 0 || n.mesh >= int(scene.meshes.size())) continue;
    const int m = scene.meshes[size_t(n.mesh)].material;
    if (m >= 0 && m < int(used.size())) used[size_t(m)] = true;
  }
  return used;
}
}  // namespace

bool lightEmits(const QuadLight& light) { return maxComponent(light.radiance) > 0 && light.area() > 0; }
bool lightEmits(const PointLight& light) { return maxComponent(light.intensity) > 0; }

EffectSet EffectSet::fromScene(const Scene& scene) {
  EffectSet e;
  // A light that emits nothing (zero radiance, or a quad of zero area) adds nothing to any
  // pixel: it is no effect and casts no rays.
  for (const QuadLight& l : scene.quadLights) e.softShadows |= lightEmits(l);
  for (const PointLight& l : scene.pointLights) e.hardShadows |= lightEmits(l);
  e.ambientOcclusion = maxComponent(scene.settings.background) > 0;
  e.depthOfField = scene.camera.aperture > 0;
  const std::vector<bool> used = materialsInUse(scene);
  for (size_t i = 0; i < scene.materials.size(); ++i) {
    if (!used[i]) continue;  // a material no instanced mesh uses turns nothing on
    const Material& m = scene.materials[i];
    e.mirror |= m.type == MaterialType::Mirror;
    e.glossy |= m.type == MaterialType::Schlick;
    e.textures |= !m.texture.empty();
    e.bump |= !m.bumpTexture.empty() && m.bumpScale != 0;
    e.displacement |= m.displacement.kind != Displacement::Kind::None && m.displacement.amplitude != 0;
  }
  // The file may switch an effect off (or on where the scene has what it needs).
  for (const auto& [name, on] : scene.settings.effects) {
    bool* flag = effectFlag(e, name);
    if (!flag) throw Error("unknown effect '{}' in render.effects", name);
    *flag = *flag && on;
  }
  return e;
}

std::string EffectSet::describe() const {
  std::string s;
  EffectSet copy = *this;
  for (const char* name : kEffectNames)
    if (*effectFlag(copy, name)) s += (s.empty() ? "" : " ") + std::string(name);
  return s.empty() ? "none" : s;
}

}  // namespace razor
