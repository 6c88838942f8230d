#include "razor/shade/texture.h"

#include <OpenImageIO/texture.h>

#include "razor/core/error.h"

namespace razor {

namespace {
OIIO::TextureSystem* system(void* p) { return static_cast<OIIO::TextureSystem*>(p); }

// The one texture system of the process (its cache and open files live across frames).
OIIO::TextureSystem* sharedSystem() {
  static OIIO::TextureSystem* ts = [] {
    OIIO::TextureSystem* t = OIIO::TextureSystem::create(true);
    t->attribute("automip", 1);           // mipmap plain images in memory
    t->attribute("autotile", 64);
    t->attribute("max_memory_MB", 1024.0f);
    return t;
  }();
  return ts;
}

void* openTexture(OIIO::TextureSystem* ts, const std::string& file, const std::string& material,
                  const char* role, int* channels) {
  OIIO::TextureSystem::TextureHandle* h = ts->get_texture_handle(OIIO::ustring(file));
  OIIO::ImageSpec spec;
  if (!h || !ts->get_imagespec(h, nullptr, 0, spec)) {
    std::string why = ts->geterror();
    throw Error("material '{}': cannot read {} texture '{}'{}{}", material, role, file, why.empty() ? "" : ": ", why);
  }
  if (channels) *channels = spec.nchannels;
  return h;
}

OIIO::TextureOpt options() {
  OIIO::TextureOpt opt;
  opt.swrap = opt.twrap = OIIO::TextureOpt::WrapPeriodic;
  return opt;
}
}  // namespace

TextureMaps::TextureMaps(const Scene& scene, const EffectSet& effects) {
  const size_t n = scene.materials.size();
  albedo_.assign(n, nullptr);
  bump_.assign(n, nullptr);
  albedoChannels_.assign(n, 0);
  bumpScale_.assign(n, 0.f);
  if (!effects.textures && !effects.bump) return;
  system_ = sharedSystem();
  for (size_t i = 0; i < n; ++i) {
    const Material& m = scene.materials[i];
    if (effects.textures && !m.texture.empty())
      albedo_[i] = openTexture(system(system_), m.texture, m.name, "albedo", &albedoChannels_[i]);
    if (effects.bump && !m.bumpTexture.empty() && m.bumpScale != 0) {
      bump_[i] = openTexture(system(system_), m.bumpTexture, m.name, "bump", nullptr);
      bumpScale_[i] = m.bumpScale;
    }
    any_ |= albedo_[i] || bump_[i];
  }
}

TextureMaps::~TextureMaps() = default;

Vec3f TextureMaps::albedo(int material, Vec2f uv, Vec2f d0, Vec2f d1) const {
  OIIO::TextureOpt opt = options();
  float rgb[3] = {0, 0, 0};
  const int channels = std::min(albedoChannels_[size_t(material)], 3);
  opt.fill = 0;
  auto* h = static_cast<OIIO::TextureSystem::TextureHandle*>(albedo_[size_t(material)]);
  system(system_)->texture(h, nullptr, opt, uv.x, 1 - uv.y, d0.x, -d0.y, d1.x, -d1.y, channels, rgb);
  if (channels == 1) rgb[1] = rgb[2] = rgb[0];
  return {rgb[0], rgb[1], rgb[2]};
}

float TextureMaps::height(int material, Vec2f uv, Vec2f d0, Vec2f d1) const {
  OIIO::TextureOpt opt = options();
  float h = 0;
  auto* handle = static_cast<OIIO::TextureSystem::TextureHandle*>(bump_[size_t(material)]);
  system(system_)->texture(handle, nullptr, opt, uv.x, 1 - uv.y, d0.x, -d0.y, d1.x, -d1.y, 1, &h);
  return h;
}

}  // namespace razor
