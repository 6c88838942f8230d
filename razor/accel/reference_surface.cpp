#include "razor/accel/reference_surface.h"

#include <algorithm>

#include "razor/accel/multires_engine.h"

namespace razor {

ReferenceSurface makeReferenceSurface(const Scene& scene, int width, int height, float micropolygonPixels,
                                      const std::function<void(float, float, Ray*, RayDifferential*)>& cameraRay,
                                      int probesPerSide, bool displacement) {
  // Micropolygons of a quarter pixel (or 4x smaller than asked, if smaller), one level finer than
  // the finest level the probes' first hits need: one surface for a whole sweep of micropolygon
  // sizes from a pixel up.
  auto reference = std::make_unique<MultiresEngine>();
  MultiresSettings settings;
  settings.micropolygonPixels = std::min(0.25f, micropolygonPixels / 4);
  settings.displacement = displacement;
  // One fixed level: no multi-scale tree (its finer levels' subtrees would make every level
  // between the base leaves' and the reference's), the same hits.
  settings.gridCells = 0;
  reference->build(scene, settings);
  ReferenceSurface out;
  out.level = std::min(reference->uniformLevel(width, height, cameraRay, probesPerSide) + 1, reference->levels().count - 1);
  reference->setFixedLevel(out.level);
  out.engine = std::move(reference);
  return out;
}

}  // namespace razor
