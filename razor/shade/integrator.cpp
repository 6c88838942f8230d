#include "razor/shade/integrator.h"

#include <cmath>

#include "razor/core/traversal_counts.h"
#include "razor/shade/secondary_rays.h"

namespace razor {

Vec3f offsetRayOrigin(Vec3f p, Vec3f error, Vec3f n, Vec3f w) {
  const float d = dot(abs(n), error);
  Vec3f offset = n * d;
  if (dot(w, n) < 0) offset = -offset;
  Vec3f po = p + offset;
  for (int i = 0; i < 3; ++i) {
    if (offset[i] > 0) po[i] = nextFloatUp(po[i]);
    else if (offset[i] < 0) po[i] = nextFloatDown(po[i]);
  }
  return po;
}

namespace {

// Schlick's approximation of the Fresnel reflectance.
Vec3f schlickFresnel(Vec3f r0, float cosTheta) {
  float m = std::clamp(1 - cosTheta, 0.f, 1.f);
  float m5 = (m * m) * (m * m) * m;
  return r0 + (Vec3f(1.f) - r0) * m5;
}

// A cosine-weighted direction about n.
Vec3f cosineHemisphere(Vec3f n, float u1, float u2) {
  float r = std::sqrt(u1), phi = 2 * kPi * u2;
  Vec3f s, t;
  coordinateSystem(n, &s, &t);
  return s * (r * std::cos(phi)) + t * (r * std::sin(phi)) + n * std::sqrt(std::max(0.f, 1 - u1));
}

}  // namespace

Vec3f leaveSurface(const SurfaceHit& hit, Vec3f w) {
  return offsetRayOrigin(hit.position, hit.positionError + Vec3f(hit.lodSlack), hit.geometricNormal, w);
}

Integrator::Integrator(const Scene& scene, const Accelerator& accel, const EffectSet& effects,
                       const ShadingSettings& settings)
    : scene_(scene), accel_(accel), effects_(effects), settings_(settings), maps_(scene, effects), phaseOne_(maps_) {
  shaded_.resize(scene.materials.size());
  for (size_t m = 0; m < shaded_.size(); ++m) shaded_[m] = maps_.hasAlbedo(int(m)) || maps_.hasBump(int(m));
  // Strata as square as the count allows: n = x * y with x the largest divisor <= sqrt(n)
  // (0 rays: no strata; direct() then casts none).
  const int n = std::max(1, settings_.shadowRaysPerLight);
  shadowGridX_ = int(std::sqrt(float(n)));
  while (n % shadowGridX_) --shadowGridX_;
  shadowGridY_ = n / shadowGridX_;
}

void Integrator::setRayCounts(int shadowRaysPerLight, int aoRays) {
  settings_.shadowRaysPerLight = shadowRaysPerLight;
  settings_.aoRays = aoRays;
  // The constructor's strata for the new count.
  const int n = std::max(1, shadowRaysPerLight);
  shadowGridX_ = int(std::sqrt(float(n)));
  while (n % shadowGridX_) --shadowGridX_;
  shadowGridY_ = n / shadowGridX_;
}

bool Integrator::traceClosest(const Ray& ray, const RayDifferential& diff, RayType type,
                              SurfaceHit* hit, ThreadCounters& counters) const {
  counters.rays[size_t(type)]++;
  const RayTypeLabel label(type);  // for engines that count their traversal per ray type
  const uint64_t start = cycleCount();
  bool found = accel_.intersect(ray, diff, hit);
  counters.traceCycles += cycleCount() - start;
  return found;
}

bool Integrator::traceOccluded(const Ray& ray, const RayDifferential& diff, RayType type,
                               ThreadCounters& counters) const {
  counters.rays[size_t(type)]++;
  const RayTypeLabel label(type);
  const uint64_t start = cycleCount();
  bool blocked = accel_.occluded(ray, diff);
  counters.traceCycles += cycleCount() - start;
  return blocked;
}

void Integrator::traceOccluded(const ShadowBatch& batch, RayType type, bool* blocked, ThreadCounters& counters) const {
  counters.rays[size_t(type)] += uint64_t(batch.count);
  const RayTypeLabel label(type);
  const uint64_t start = cycleCount();
  accel_.occludedPacket(batch.rays, batch.diffs, batch.count, blocked);
  counters.traceCycles += cycleCount() - start;
}

void Integrator::traceCameraRays(const Ray* rays, const RayDifferential* diffs, int count, SurfaceHit* hits,
                                 bool* found, ThreadCounters& counters) const {
  counters.rays[size_t(RayType::Camera)] += uint64_t(count);
  const RayTypeLabel label(RayType::Camera);
  const uint64_t start = cycleCount();
  accel_.intersectPacket(rays, diffs, count, hits, found);
  counters.traceCycles += cycleCount() - start;
}

Vec3f Integrator::radiance(const Ray& ray, const RayDifferential& diff, SampleStream& stream,
                           ThreadCounters& counters, int depth) const {
  SurfaceHit hit;
  const RayType type = depth == 0 ? RayType::Camera : RayType::Reflection;
  const bool found = traceClosest(ray, diff, type, &hit, counters);
  return shade(ray, diff, found ? &hit : nullptr, stream, counters, depth);
}

Vec3f Integrator::shade(const Ray& ray, const RayDifferential& diff, const SurfaceHit* traced, SampleStream& stream,
                        ThreadCounters& counters, int depth) const {
  if (!traced) return scene_.settings.background;
  counters.shadedHits++;
  SurfaceHit hit = *traced;  // its geometric normal is turned toward the ray below

  const Material& m = scene_.materials[hit.material];
  const Vec3f wo = -normalize(ray.direction);
  // The view-independent surface values (phase one) where the material has any.
  SurfacePoint sp{m.albedo, hit.shadingNormal};
  if (shaded_[size_t(hit.material)]) sp = surface(ray, diff, hit, sp, counters);
  // Two-sided surfaces: face both normals toward the arriving ray.
  Vec3f ng = dot(hit.geometricNormal, wo) < 0 ? -hit.geometricNormal : hit.geometricNormal;
  Vec3f n = dot(sp.normal, ng) < 0 ? -sp.normal : sp.normal;
  hit.geometricNormal = ng;

  Vec3f color(0.f);
  Vec3f diffuseWeight = sp.albedo;
  Vec3f specularWeight(0.f);
  if (m.type == MaterialType::Mirror) {
    diffuseWeight = Vec3f(0.f);
    specularWeight = m.reflectance;
  } else if (m.type == MaterialType::Schlick && effects_.glossy) {
    // Glossy off leaves the diffuse base alone, the plain Lambertian albedo: the coat's
    // reflection and the (1 - F) it takes from the base are one term, removed together.
    Vec3f f = schlickFresnel(m.reflectance, std::max(0.f, dot(n, wo)));
    diffuseWeight = sp.albedo * (Vec3f(1.f) - f);
    specularWeight = f;
  }

  // The beam's width at the hit: the scale at which rays leaving it start.
  const float footprint = BeamWidth(ray, diff).at(hit.t);
  if (maxComponent(diffuseWeight) > 0) {
    if (effects_.anyShadows()) color += direct(hit, n, footprint, diffuseWeight, stream, counters);
    if (effects_.ambientOcclusion) {
      const uint64_t start = cycleCount();
      color += ambient(hit, n, footprint, diffuseWeight, stream, counters);
      counters.effectCycles[size_t(EffectTimer::AmbientOcclusion)] += cycleCount() - start;
    }
  }
  const bool reflects = (m.type == MaterialType::Mirror && effects_.mirror) ||
                        (m.type == MaterialType::Schlick && effects_.glossy);
  if (reflects && maxComponent(specularWeight) > 0 && depth < settings_.maxDepth) {
    Ray r;
    r.direction = reflect(ray.direction, n);
    r.origin = leaveSurface(hit, r.direction);
    const uint64_t start = cycleCount();
    const RayDifferential rd = reflectedDifferential(ray, diff, hit.t, n, footprint);
    color += specularWeight * radiance(r, rd, stream, counters, depth + 1);
    if (depth == 0) counters.effectCycles[size_t(EffectTimer::Reflection)] += cycleCount() - start;
  }
  return color;
}

SurfacePoint Integrator::surface(const Ray& ray, const RayDifferential& diff, const SurfaceHit& hit,
                                 SurfacePoint base, ThreadCounters& counters) const {
  // Split: phase one where the engine tells the grid (the cache times itself, and only its
  // fills cost); engines without lattices shade at the hit.
  if (settings_.mode == ShadingMode::Split && hit.lattice) {
    counters.pointsShadedSplit++;
    return phaseOne_.interpolate(hit, base, counters);
  }
  counters.pointsShadedAtHit++;
  const uint64_t start = cycleCount();
  SurfacePoint s = shadeHitPoint(maps_, ray, diff, hit, base, counters);
  counters.effectCycles[size_t(EffectTimer::HitShader)] += cycleCount() - start;
  return s;
}

Vec3f Integrator::direct(const SurfaceHit& hit, Vec3f n, float footprint, Vec3f albedo,
                         SampleStream& stream, ThreadCounters& counters) const {
  const Vec3f f = albedo * (1 / kPi);  // Lambertian BRDF
  Vec3f sum(0.f);
  if (effects_.softShadows && settings_.shadowRaysPerLight > 0) {
    const uint64_t start = cycleCount();
    const int count = shadowGridX_ * shadowGridY_;
    for (const QuadLight& light : scene_.quadLights) {
      if (!lightEmits(light)) continue;  // adds nothing: no rays
      const Vec3f ln = light.normal();
      const float area = light.area();
      // The area-light pair: neighbouring samples one stratum apart on the light.
      const RayDifferential shadowDiff =
          areaLightDifferential(footprint, light.edge0 / float(shadowGridX_), light.edge1 / float(shadowGridY_));
      // The light's shadow rays leave one point for one quad: traced together as packets,
      // a batch at a time (the samples are drawn in the same order as one by one).
      Vec3f lightSum(0.f);
      for (int first = 0; first < count; first += ShadowBatch::kSize) {
        ShadowBatch batch;
        float weight[ShadowBatch::kSize];
        for (int s = first; s < std::min(count, first + ShadowBatch::kSize); ++s) {
          const float jitterU = stream.next(), jitterV = stream.next();
          float u, v;
          Stratified2D::sample(s, shadowGridX_, shadowGridY_, jitterU, jitterV, &u, &v);
          const Vec3f y = light.corner + light.edge0 * u + light.edge1 * v;
          Vec3f toLight = y - hit.position;
          const float dist2 = dot(toLight, toLight);
          if (!(dist2 > 0)) continue;
          const Vec3f wi = toLight / std::sqrt(dist2);
          const float cosSurface = dot(n, wi), cosLight = -dot(ln, wi);
          if (cosSurface <= 0 || cosLight <= 0 || dot(hit.geometricNormal, wi) <= 0) continue;
          Ray& shadow = batch.rays[batch.count];
          shadow.origin = leaveSurface(hit, wi);
          shadow.direction = y - shadow.origin;
          shadow.tMax = 1 - 1e-4f;
          batch.diffs[batch.count] = shadowDiff;
          weight[batch.count++] = cosSurface * cosLight / dist2;
        }
        bool blocked[ShadowBatch::kSize];
        traceOccluded(batch, RayType::AreaShadow, blocked, counters);
        for (int k = 0; k < batch.count; ++k)
          if (!blocked[k]) lightSum += light.radiance * weight[k];
      }
      sum += lightSum * (area / count);
    }
    counters.effectCycles[size_t(EffectTimer::SoftShadows)] += cycleCount() - start;
  }
  if (effects_.hardShadows) {
    const uint64_t start = cycleCount();
    RayDifferential shadowDiff;  // towards a point: the footprint alone
    shadowDiff.originScale = footprint;
    for (const PointLight& light : scene_.pointLights) {
      if (!lightEmits(light)) continue;
      Vec3f toLight = light.position - hit.position;
      const float dist2 = dot(toLight, toLight);
      if (!(dist2 > 0)) continue;
      const Vec3f wi = toLight / std::sqrt(dist2);
      const float cosSurface = dot(n, wi);
      if (cosSurface <= 0 || dot(hit.geometricNormal, wi) <= 0) continue;
      Ray shadow;
      shadow.origin = leaveSurface(hit, wi);
      shadow.direction = light.position - shadow.origin;
      shadow.tMax = 1 - 1e-4f;
      if (traceOccluded(shadow, shadowDiff, RayType::PointShadow, counters)) continue;
      sum += light.intensity * (cosSurface / dist2);
    }
    counters.effectCycles[size_t(EffectTimer::HardShadows)] += cycleCount() - start;
  }
  return sum * f;
}

Vec3f Integrator::ambient(const SurfaceHit& hit, Vec3f n, float footprint, Vec3f albedo,
                          SampleStream& stream, ThreadCounters& counters) const {
  // Diffuse reflection of a uniform sky of radiance B: albedo * B * (visible fraction, cosine
  // weighted), estimated with cosine-distributed rays.
  const int count = settings_.aoRays;
  if (count <= 0) return Vec3f(0.f);  // 0 rays: no ambient occlusion term
  int visible = 0;
  for (int first = 0; first < count; first += ShadowBatch::kSize) {
    ShadowBatch batch;  // one point's rays, as packets
    for (int s = first; s < std::min(count, first + ShadowBatch::kSize); ++s) {
      const float u1 = stream.next(), u2 = stream.next();
      Vec3f w = cosineHemisphere(n, u1, u2);
      if (dot(w, hit.geometricNormal) <= 0) continue;
      Ray& r = batch.rays[batch.count];
      r.origin = leaveSurface(hit, w);
      r.direction = w;
      batch.diffs[batch.count++] = hemisphereDifferential(footprint, w, count);
    }
    bool blocked[ShadowBatch::kSize];
    traceOccluded(batch, RayType::AmbientOcclusion, blocked, counters);
    for (int k = 0; k < batch.count; ++k) visible += blocked[k] ? 0 : 1;
  }
  return albedo * scene_.settings.background * (float(visible) / count);
}

}  // namespace razor
