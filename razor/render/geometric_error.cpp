#include "razor/render/geometric_error.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "razor/accel/reference_surface.h"
#include "razor/core/rng.h"
#include "razor/render/error_estimate.h"

namespace razor {

namespace {

// One probe pixel's sums over its samples, per channel: the differences, their squares, the
// reference's values.
struct ProbeSums {
  Vec3f difference{0.f}, squared{0.f}, reference{0.f};
};

// The image-terms measurement (geometric_error.h): the probes' pixels, each shaded S times on
// both engines with the same random numbers.
void measureRadiance(const Scene& scene, const Accelerator& referenceEngine, int width, int height,
                     const std::function<void(float, float, Ray*, RayDifferential*)>& cameraRay, int probesPerSide,
                     const RadianceProbes& probes, GeometricError* out) {
  const Integrator reference(scene, referenceEngine, probes.effects, probes.shading);
  const int count = probesPerSide * probesPerSide, samples = std::max(2, probes.samples);
  std::vector<ProbeSums> sums(static_cast<size_t>(count));
  tbb::parallel_for(tbb::blocked_range<int>(0, count), [&](const tbb::blocked_range<int>& range) {
    ThreadCounters counters;  // a measurement's rays, not the frame's
    for (int probe = range.begin(); probe < range.end(); ++probe) {
      const int px = int((probe % probesPerSide + 0.5f) * float(width) / probesPerSide);
      const int py = int((probe / probesPerSide + 0.5f) * float(height) / probesPerSide);
      ProbeSums& sum = sums[size_t(probe)];
      for (int s = 0; s < samples; ++s) {
        SampleStream frameStream(uint32_t(probe), uint32_t(s), probes.seed ^ 0x6765'6f6d'6572'7272ULL);
        const float jx = frameStream.next(), jy = frameStream.next();
        Ray ray;
        RayDifferential diff;
        cameraRay(float(px) + jx, float(py) + jy, &ray, &diff);
        SampleStream referenceStream = frameStream;  // the same draws from here on
        const Vec3f f = probes.frame->radiance(ray, diff, frameStream, counters);
        const Vec3f r = reference.radiance(ray, diff, referenceStream, counters);
        if (!isFinite(f) || !isFinite(r)) continue;
        const Vec3f d = f - r;
        sum.difference += d;
        sum.squared += d * d;
        sum.reference += r;
      }
    }
  });
  double mse = 0, relmse = 0;
  for (const ProbeSums& sum : sums)
    for (int c = 0; c < 3; ++c) {
      const double mean = double(sum.difference[c]) / samples, ref = double(sum.reference[c]) / samples;
      const double variance = (double(sum.squared[c]) - samples * mean * mean) / (samples - 1);
      const double bias2 = mean * mean - variance / samples;  // E[dbar^2] = E[d]^2 + Var(d) / S
      mse += bias2;
      relmse += bias2 / (ref * ref + kRelMseEpsilon);
    }
  out->radianceProbes = uint64_t(count);
  out->radianceSamples = samples;
  out->mse = mse / (3.0 * count);
  out->relmse = relmse / (3.0 * count);
}

}  // namespace

GeometricError measureGeometricError(const Scene& scene, const Accelerator& engine, int width, int height,
                                     float micropolygonPixels,
                                     const std::function<void(float, float, Ray*, RayDifferential*)>& cameraRay,
                                     int probesPerSide, bool displacement, const RadianceProbes* radiance) {
  GeometricError out;
  if (probesPerSide <= 0) return out;
  const ReferenceSurface reference =
      makeReferenceSurface(scene, width, height, micropolygonPixels, cameraRay, probesPerSide, displacement);
  out.referenceLevel = reference.level;
  if (radiance && radiance->frame)
    measureRadiance(scene, *reference.engine, width, height, cameraRay, probesPerSide, *radiance, &out);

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
