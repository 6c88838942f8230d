#include "razor/render/effects.h"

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
}  // namespace

EffectSet EffectSet::fromScene(const Scene& scene) {
  EffectSet e;
  e.softShadows = !scene.quadLights.empty();
  e.hardShadows = !scene.pointLights.empty();
  e.ambientOcclusion = maxComponent(scene.settings.background) > 0;
  e.depthOfField = scene.camera.aperture > 0;
  for (const Material& m : scene.materials) {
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
