// The reference a geometric-error measurement compares a frame's surface with: the
// multiresolution engine at one uniform level, one finer than what quarter-pixel micropolygons
// need at the probes' first hits (chord error falls 4x per level, so the reference is within a
// few percent of the limit surface). Built here so that the renderer sees engines only through
// their interface (render/geometric_error.cpp asks for it).
#pragma once

#include <functional>
#include <memory>

#include "razor/accel/accelerator.h"
#include "razor/scene/scene.h"

namespace razor {

struct ReferenceSurface {
  std::unique_ptr<Accelerator> engine;
  int level = -1;  // the uniform level it traces
};

// `cameraRay(px, py, ...)` makes the camera ray through a film position; `probesPerSide`^2
// probes at pixel centres decide the level.
ReferenceSurface makeReferenceSurface(const Scene& scene, int width, int height, float micropolygonPixels,
                                      const std::function<void(float, float, Ray*, RayDifferential*)>& cameraRay,
                                      int probesPerSide, bool displacement);

}  // namespace razor
