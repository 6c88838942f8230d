#include "razor/render/geometric_error.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "razor/accel/reference_surface.h"

namespace razor {

GeometricError measureGeometricError(const Scene& scene, const Accelerator& engine, int width, int height,
                                     float micropolygonPixels,
                                     const std::function<void(float, float, Ray*, RayDifferential*)>& cameraRay,
                                     int probesPerSide, bool displacement) {
  GeometricError out;
  if (probesPerSide <= 0) return out;
  const ReferenceSurface reference =
      makeReferenceSurface(scene, width, height, micropolygonPixels, cameraRay, probesPerSide, displacement);
  out.referenceLevel = reference.level;

  std::vector<double> errors;
  errors.reserve(size_t(probesPerSide) * probesPerSide);
  for (int y = 0; y < probesPerSide; ++y)
    for (int x = 0; x < probesPerSide; ++x) {
      Ray ray;
      RayDifferential diff;
      cameraRay((x + 0.5f) * float(width) / probesPerSide, (y + 0.5f) * float(height) / probesPerSide, &ray, &diff);
      SurfaceHit hit, ref;
      const bool h = engine.intersect(ray, diff, &hit), r = reference.engine->intersect(ray, diff, &ref);
      if (h != r) ++out.silhouetteMisses;
      if (!h || !r) continue;
      const float footprint = BeamWidth(ray, diff).at(ref.t);
      if (!(footprint > 0)) continue;
      // Distance off the reference surface (along its normal): along the ray it would grow
      // without bound at grazing angles for the same surface deviation.
      errors.push_back(std::abs(double(dot(hit.position - ref.position, ref.geometricNormal))) / footprint);
    }
  out.probes = errors.size();
  if (errors.empty()) return out;
  double sum = 0;
  for (double e : errors) sum += e;
  out.meanPixels = sum / double(errors.size());
  std::sort(errors.begin(), errors.end());
  out.p99Pixels = errors[std::min(errors.size() - 1, size_t(0.99 * double(errors.size())))];
  out.maxPixels = errors.back();
  return out;
}

}  // namespace razor
