// Quality presets after the paper's Figure 6: antialiasing samples, shadow and ambient
// occlusion rays per primary ray, and the micropolygon edge target in pixels.
#pragma once

#include <string>

namespace razor {

struct QualityPreset {
  const char* name;
  int samplesPerPixel;
  int shadowRaysPerLight;   // per primary ray, per area light
  int aoRays;               // per primary ray, when ambient occlusion is on
  float micropolygonPixels; // micropolygon edge length target, in pixels
};

// fast: 1 sample, 1 shadow ray, 8-pixel micropolygons; balanced: 4, 4, 4 px; high: 8 samples,
// 8 shadow rays, micropolygons of at most 2 pixels in area (edge sqrt(2) px). batch: the
// paper's Figure 7 comparison with a batch renderer: 16x supersampling and 96 shadow rays per
// pixel per light (6 per sample), micropolygons of at most 2 pixels (the figure's two lights
// are the scene's).
inline constexpr QualityPreset kQualityPresets[] = {
    {"fast", 1, 1, 2, 8.f},
    {"balanced", 4, 4, 4, 4.f},
    {"high", 8, 8, 8, 1.41421356f},
    {"batch", 16, 6, 6, 1.41421356f},
};

// Throws razor::Error naming the valid presets.
const QualityPreset& qualityPreset(const std::string& name);

}  // namespace razor
