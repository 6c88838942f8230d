// Geometric error as the camera sees it: how far the frame's surface lies from a much finer
// tessellation of the same scene, in pixels, measured along a grid of probe camera rays: the
// distance of each hit from the reference surface along the reference's normal, divided by the
// pixel footprint there. The reference: razor/accel/reference_surface.h. Used by the lod_accuracy
// experiment to put geometric accuracy beside frame time, for any engine (Razor's or Embree's).
#pragma once

#include <cstdint>
#include <functional>

#include "razor/accel/accelerator.h"
#include "razor/scene/scene.h"

namespace razor {

struct GeometricError {
  uint64_t probes = 0;           // probe rays that hit both surfaces
  uint64_t silhouetteMisses = 0;  // probes that hit one surface only (a silhouette moved)
  double meanPixels = 0;         // mean |(p - p_ref) . n_ref| / pixel footprint at the hit
  double p99Pixels = 0;
  double maxPixels = 0;
  int referenceLevel = -1;
};

// `engine` is the frame's engine, ready to trace; `cameraRay(px, py, ...)` makes the camera ray
// through a film position; `probesPerSide`^2 probes at pixel centres.
GeometricError measureGeometricError(const Scene& scene, const Accelerator& engine, int width, int height,
                                     float micropolygonPixels,
                                     const std::function<void(float, float, Ray*, RayDifferential*)>& cameraRay,
                                     int probesPerSide, bool displacement);

}  // namespace razor
