// Hit-point shading for now (split-phase shading arrives with its issue): Lambertian and
// Schlick BRDFs, mirror reflection, quad area lights sampled with stratified shadow rays (soft
// shadows), point lights (hard shadows), and ambient occlusion against a uniform sky. Values
// are physically based radiance: a quad light of radiance L over a Lambertian surface of
// albedo rho gives rho / pi * L * integral of cos cos / d^2 over the light, up to noise.
#pragma once

#include "razor/accel/accelerator.h"
#include "razor/core/rng.h"
#include "razor/core/stats.h"
#include "razor/render/effects.h"
#include "razor/scene/scene.h"

namespace razor {

struct ShadingSettings {
  int shadowRaysPerLight = 4;
  int aoRays = 4;
  int maxDepth = 4;
};

class Integrator {
 public:
  Integrator(const Scene& scene, const Accelerator& accel, const EffectSet& effects,
             const ShadingSettings& settings);

  // Radiance arriving along the ray. `stream` is the (pixel, sample)'s random numbers.
  Vec3f radiance(const Ray& ray, const RayDifferential& diff, SampleStream& stream,
                 ThreadCounters& counters, int depth = 0) const;

 private:
  bool traceClosest(const Ray& ray, const RayDifferential& diff, RayType type, SurfaceHit* hit,
                    ThreadCounters& counters) const;
  bool traceOccluded(const Ray& ray, const RayDifferential& diff, RayType type,
                     ThreadCounters& counters) const;
  // `footprint`: the arriving beam's width at the hit, where the rays these spawn start.
  Vec3f direct(const SurfaceHit& hit, Vec3f n, float footprint, Vec3f albedo, SampleStream& stream,
               ThreadCounters& counters) const;
  Vec3f ambient(const SurfaceHit& hit, Vec3f n, float footprint, Vec3f albedo, SampleStream& stream,
                ThreadCounters& counters) const;

  const Scene& scene_;
  const Accelerator& accel_;
  EffectSet effects_;
  ShadingSettings settings_;
  int shadowGridX_, shadowGridY_;  // strata of the shadow-ray samples on each light
};

// The origin of a ray leaving a surface point in direction w: moved off the surface by the
// point's error bound along the normal, then rounded away from it (pbrt-v4, 6.8.6), so the
// ray cannot hit the surface it leaves.
Vec3f offsetRayOrigin(Vec3f p, Vec3f error, Vec3f n, Vec3f w);

}  // namespace razor
