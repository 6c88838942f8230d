// Phase two of shading (paper 4.3), the Integrator, and the effects it runs: the surface's
// view-independent values (albedo from a texture, bumped normal) come from the surface shader
// (shade/surface_shader.h), interpolated from phase one's cache at the grid's vertices
// (split-phase shading, shade/phase_one.h) or evaluated at the hit (hit-point shading, the
// hit_shading variant); then Lambertian and Schlick BRDFs, mirror
// reflection, quad area lights sampled with stratified shadow rays (soft shadows), point lights
// (hard shadows), and ambient occlusion against a uniform sky. Only the frame's effects run
// (EffectSet): a material's texture or bump map is read only when the effect is on. Values
// are physically based radiance: a quad light of radiance L over a Lambertian surface of
// albedo rho gives rho / pi * L * integral of cos cos / d^2 over the light, up to noise.
#pragma once

#include <vector>

#include "razor/accel/accelerator.h"
#include "razor/core/rng.h"
#include "razor/core/stats.h"
#include "razor/scene/effects.h"
#include "razor/scene/scene.h"
#include "razor/shade/phase_one.h"

namespace razor {

enum class ShadingMode {
  Split,     // phase one at grid vertices, cached; phase two interpolates (the paper's)
  HitPoint,  // the surface shader at every hit (a conventional ray tracer)
};
// The variant's mode (razor/core/config.h's split_shading switch).
ShadingMode variantShadingMode();

struct ShadingSettings {
  int shadowRaysPerLight = 4;
  int aoRays = 4;
  int maxDepth = 4;
  ShadingMode mode = ShadingMode::Split;
};

class Integrator {
 public:
  Integrator(const Scene& scene, const Accelerator& accel, const EffectSet& effects,
             const ShadingSettings& settings);

  // Radiance arriving along the ray. `stream` is the (pixel, sample)'s random numbers.
  Vec3f radiance(const Ray& ray, const RayDifferential& diff, SampleStream& stream,
                 ThreadCounters& counters, int depth = 0) const;
  // Radiance arriving along a ray whose closest hit is already traced (`hit`; null: it missed),
  // e.g. by traceCameraRays. radiance() is the trace followed by this.
  Vec3f shade(const Ray& ray, const RayDifferential& diff, const SurfaceHit* hit, SampleStream& stream,
              ThreadCounters& counters, int depth = 0) const;
  // The same for `count` rays at once (a camera packet's hits; hits[k] null: ray k missed), each
  // with its own stream: every hit makes its shadow and AO rays first, in its own sample order,
  // then all of them are traced together, grouped by light, pairs of neighbouring hits and sample
  // (OcclusionRays::Entry::key), so that a packet holds two neighbouring points' rays to the same
  // strata of a light: coherent in the kD walk and, per point, in the lattices. Visibility does
  // not depend on the grouping: radiance[k] is what shade() gives hit k alone, bit for bit.
  void shade(int count, const Ray* rays, const RayDifferential* diffs, const SurfaceHit* const* hits,
             SampleStream* const* streams, ThreadCounters& counters, Vec3f* radiance, int depth = 0) const;
  // The closest hits of `count` camera rays traced together (Accelerator::intersectPacket),
  // counted and timed as camera rays; shade() each afterwards.
  void traceCameraRays(const Ray* rays, const RayDifferential* diffs, int count, SurfaceHit* hits, bool* found,
                       ThreadCounters& counters) const;
  // The rays per sample of soft shadows (per area light) and AO (0: none) for the passes that
  // follow: a progressive render chooses them between passes (render/progressive_plan.h),
  // keeping the frame's phase-one cache and texture maps. Never while a pass renders.
  void setRayCounts(int shadowRaysPerLight, int aoRays);
  // The frame's phase-one results so far (split-phase shading); the cache dies with the
  // Integrator, which the renderer makes per frame.
  const PhaseOneCache& phaseOne() const { return phaseOne_; }

 private:
  bool traceClosest(const Ray& ray, const RayDifferential& diff, RayType type, SurfaceHit* hit,
                    ThreadCounters& counters) const;
  // What the ray counts decide: the shadow rays' strata and the rays a hit makes at most.
  void countsChanged();
  struct OcclusionRays;
  struct PendingShade;
  // Hit `owner`'s shading up to its visibility: the surface values, the BRDF's weights, its
  // shadow and AO rays appended to `rays` (the stream's draws in the order of shading it alone)
  // and its mirror or glossy reflection, traced and shaded now (its own rays are its own).
  PendingShade prepare(const Ray& ray, const RayDifferential& diff, const SurfaceHit* traced, SampleStream& stream,
                       uint32_t owner, OcclusionRays& rays, ThreadCounters& counters, int depth) const;
  // `footprint`: the arriving beam's width at the hit, where the rays these spawn start.
  void directRays(const SurfaceHit& hit, Vec3f n, float footprint, SampleStream& stream, uint32_t owner,
                  OcclusionRays& rays, ThreadCounters& counters) const;
  void ambientRays(const SurfaceHit& hit, Vec3f n, float footprint, SampleStream& stream, uint32_t owner,
                   OcclusionRays& rays, ThreadCounters& counters) const;
  // Every ray of `rays` traced, a ray type at a time, in packets of the grouped order.
  void traceOcclusion(OcclusionRays& rays, ThreadCounters& counters) const;
  // The radiance of a prepared hit once its rays are traced.
  Vec3f finish(const PendingShade& pending, const OcclusionRays& rays) const;
  Vec3f directSum(const PendingShade& pending, const OcclusionRays& rays) const;
  Vec3f ambientSum(const PendingShade& pending, const OcclusionRays& rays) const;

  // The surface shader's values at the hit: phase one interpolated, or evaluated there.
  SurfacePoint surface(const Ray& ray, const RayDifferential& diff, const SurfaceHit& hit, SurfacePoint base,
                       ThreadCounters& counters) const;

  const Scene& scene_;
  const Accelerator& accel_;
  EffectSet effects_;
  ShadingSettings settings_;
  TextureMaps maps_;          // throws for unreadable textures
  PhaseOneCache phaseOne_;
  std::vector<uint8_t> shaded_;  // per material: has a texture or bump map in use
  int shadowGridX_, shadowGridY_;  // strata of the shadow-ray samples on each light
  size_t raysPerHit_ = 0;          // the most shadow and AO rays one hit makes
};

// The origin of a ray leaving a surface point in direction w: moved off the surface by the
// point's error bound along the normal, then rounded away from it (pbrt-v4, 6.8.6), so the
// ray cannot hit the surface it leaves.
Vec3f offsetRayOrigin(Vec3f p, Vec3f error, Vec3f n, Vec3f w);
// The origin of a ray leaving `hit` towards w: off the surface by the position's error bound
// and by the distance at which other rays may see the surface (their own level blend).
Vec3f leaveSurface(const SurfaceHit& hit, Vec3f w);

}  // namespace razor
