// Texture maps (paper 4.3: phase one "reads and filters surface colors from a texture map and
// computes normal vectors from a bump map") through OpenImageIO's TextureSystem: mipmapped
// (files made by maketx, or mipmapped in memory on first use, OIIO's automip), filtered over the
// footprint the caller gives as the (u, v) derivatives along two directions: one grid cell in
// phase one, the ray's footprint in hit-point shading.
#pragma once

#include <vector>

#include "razor/core/vecmath.h"
#include "razor/scene/effects.h"
#include "razor/scene/scene.h"

namespace razor {

class TextureMaps {
 public:
  // Opens the albedo and bump textures of every material whose effect is on (effects.textures,
  // effects.bump); throws razor::Error naming the material and the file when one cannot be read.
  TextureMaps(const Scene& scene, const EffectSet& effects);
  ~TextureMaps();
  TextureMaps(const TextureMaps&) = delete;
  TextureMaps& operator=(const TextureMaps&) = delete;

  bool hasAlbedo(int material) const { return albedo_[size_t(material)] != nullptr; }
  bool hasBump(int material) const { return bump_[size_t(material)] != nullptr; }
  float bumpScale(int material) const { return bumpScale_[size_t(material)]; }
  // Whether any material has a texture or bump map in use (phase one has work to do).
  bool any() const { return any_; }

  // Filtered lookups at uv, the footprint spanned by the uv offsets d0 and d1. Texture space:
  // s = u, t = 1 - v (images store their top row first), repeating.
  Vec3f albedo(int material, Vec2f uv, Vec2f d0, Vec2f d1) const;
  float height(int material, Vec2f uv, Vec2f d0, Vec2f d1) const;  // the bump map's first channel

 private:
  void* system_ = nullptr;             // OIIO::TextureSystem
  std::vector<void*> albedo_, bump_;   // OIIO::TextureSystem::TextureHandle per material
  std::vector<int> albedoChannels_;
  std::vector<float> bumpScale_;
  bool any_ = false;
};

}  // namespace razor
