#include "razor/shade/integrator.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <tuple>
#include <vector>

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
  countsChanged();
}

void Integrator::countsChanged() {
  // Strata as square as the count allows: n = x * y with x the largest divisor <= sqrt(n)
  // (0 rays: no strata; direct() then casts none).
  const int n = std::max(1, settings_.shadowRaysPerLight);
  shadowGridX_ = int(std::sqrt(float(n)));
  while (n % shadowGridX_) --shadowGridX_;
  shadowGridY_ = n / shadowGridX_;
  // The most shadow and AO rays a hit makes (batches reserve room for them).
  const size_t emitting = size_t(std::count_if(scene_.quadLights.begin(), scene_.quadLights.end(),
                                               [](const QuadLight& l) { return lightEmits(l); }));
  raysPerHit_ = emitting * size_t(std::max(0, settings_.shadowRaysPerLight)) + scene_.pointLights.size() +
                size_t(std::max(0, settings_.aoRays));
}

void Integrator::setRayCounts(int shadowRaysPerLight, int aoRays) {
  settings_.shadowRaysPerLight = shadowRaysPerLight;
  settings_.aoRays = aoRays;
  countsChanged();
}

namespace {

// Runs one visibility query, its cycles counted as trace and, of them, the ones a lazy engine
// spent building (LazyBuildClock) apart; returns its cycles.
template <typename Query>
uint64_t timeQuery(ThreadCounters& counters, Query&& query) {
  const uint64_t start = cycleCount(), building = lazyBuildCycles();
  query();
  const uint64_t cycles = cycleCount() - start;
  counters.traceCycles += cycles;
  counters.lazyBuildCycles += lazyBuildCycles() - building;
  return cycles;
}

}  // namespace

bool Integrator::traceClosest(const Ray& ray, const RayDifferential& diff, RayType type,
                              SurfaceHit* hit, ThreadCounters& counters) const {
  counters.rays[size_t(type)]++;
  const RayTypeLabel label(type);  // for engines that count their traversal per ray type
  bool found = false;
  timeQuery(counters, [&] { found = accel_.intersect(ray, diff, hit); });
  return found;
}

void Integrator::traceCameraRays(const Ray* rays, const RayDifferential* diffs, int count, SurfaceHit* hits,
                                 bool* found, ThreadCounters& counters) const {
  counters.rays[size_t(RayType::Camera)] += uint64_t(count);
  const RayTypeLabel label(RayType::Camera);
  timeQuery(counters, [&] { accel_.intersectPacket(rays, diffs, count, hits, found); });
}

Vec3f Integrator::radiance(const Ray& ray, const RayDifferential& diff, SampleStream& stream,
                           ThreadCounters& counters, int depth) const {
  SurfaceHit hit;
  const RayType type = depth == 0 ? RayType::Camera : RayType::Reflection;
  const bool found = traceClosest(ray, diff, type, &hit, counters);
  return shade(ray, diff, found ? &hit : nullptr, stream, counters, depth);
}

// At most this many hits are prepared before their rays are traced (a camera block's pixels).
constexpr int kMaxShadeBatch = 16;

// The shadow and AO rays of a batch of hits, made first and traced together afterwards.
struct Integrator::OcclusionRays {
  struct Entry {
    Ray ray;
    RayDifferential diff;
    RayType type;
    uint32_t group;  // the quad or point light's index (AO: 0)
    uint32_t slot;   // the sample's number among its point's rays to that light or the sky
    uint32_t owner;  // the hit that made it (its number in the batch)
    float weight;    // its term if it is not blocked (AO: unused)
    bool blocked;
    // Packets are filled in this order: by ray type and light, then by pairs of neighbouring
    // hits (a camera packet's pixels, row by row), then by sample, then by hit. So a packet of
    // area-light shadow rays holds two points' rays to the same strata of a light: rays from
    // one origin share the lattice cells they cross, and rays from neighbouring points the kD
    // nodes. Counted on Courtyard (razor-counters, size 8, 256x256, balanced): 7.4 packet steps
    // per shadow ray (kD nodes, boxes, lattice nodes, triangles, blends), 12.1 for one point's 4
    // rays alone, 9.9 for eight points' rays to one stratum; AO 19.6, 25.0 and 20.3. The hits'
    // rays are made hit by hit, so the entry's own index breaks ties in hit order.
    unsigned __int128 key(uint32_t index) const {
      using U = unsigned __int128;
      return U(uint32_t(type)) << 120 | U(group) << 88 | U(owner / 2) << 64 | U(slot) << 32 | U(index);
    }
  };
  std::vector<Entry> entries;
  // traceOcclusion's scratch: the grouped order and each ray type's rays in it.
  std::vector<unsigned __int128> order;
  std::vector<Ray> packetRays;
  std::vector<RayDifferential> packetDiffs;
  std::unique_ptr<bool[]> packetBlocked;
  size_t packetCapacity = 0;

  void clear() { entries.clear(); }
  Entry& add(RayType type, uint32_t group, uint32_t slot, uint32_t owner) {
    Entry& e = entries.emplace_back();
    e.type = type, e.group = group, e.slot = slot, e.owner = owner;
    e.weight = 0, e.blocked = false;
    return e;
  }
};

// A hit's shading up to the visibility of its rays.
struct Integrator::PendingShade {
  bool hit = false;  // false: the ray missed (the background)
  bool diffuse = false;  // the direct and ambient terms apply
  bool reflects = false;
  Vec3f diffuseWeight{0.f}, specularWeight{0.f};
  Vec3f reflected{0.f};  // the radiance arriving along the reflected ray
  uint32_t firstRay = 0, endRay = 0;  // its rays in OcclusionRays::entries
};

Vec3f Integrator::shade(const Ray& ray, const RayDifferential& diff, const SurfaceHit* traced, SampleStream& stream,
                        ThreadCounters& counters, int depth) const {
  Vec3f radiance;
  SampleStream* streams[1] = {&stream};
  shade(1, &ray, &diff, &traced, streams, counters, &radiance, depth);
  return radiance;
}

void Integrator::shade(int count, const Ray* rays, const RayDifferential* diffs, const SurfaceHit* const* hits,
                       SampleStream* const* streams, ThreadCounters& counters, Vec3f* radiance, int depth) const {
  // A batch's rays live in the call (not in thread-local storage: a thread that waits inside a
  // trace, for a lazy node another thread expands in parallel, may render another tile meanwhile).
  OcclusionRays occlusion;
  occlusion.entries.reserve(size_t(std::min(count, kMaxShadeBatch)) * raysPerHit_);
  PendingShade pending[kMaxShadeBatch];
  for (int first = 0; first < count; first += kMaxShadeBatch) {
    const int n = std::min(count - first, kMaxShadeBatch);
    for (int k = 0; k < n; ++k)
      pending[k] = prepare(rays[first + k], diffs[first + k], hits[first + k], *streams[first + k], uint32_t(k),
                           occlusion, counters, depth);
    traceOcclusion(occlusion, counters);
    for (int k = 0; k < n; ++k) radiance[first + k] = finish(pending[k], occlusion);
    occlusion.clear();
  }
}

Integrator::PendingShade Integrator::prepare(const Ray& ray, const RayDifferential& diff, const SurfaceHit* traced,
                                             SampleStream& stream, uint32_t owner, OcclusionRays& rays,
                                             ThreadCounters& counters, int depth) const {
  PendingShade p;
  p.firstRay = p.endRay = uint32_t(rays.entries.size());
  if (!traced) return p;
  p.hit = true;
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

  p.diffuseWeight = sp.albedo;
  if (m.type == MaterialType::Mirror) {
    p.diffuseWeight = Vec3f(0.f);
    p.specularWeight = m.reflectance;
  } else if (m.type == MaterialType::Schlick && effects_.glossy) {
    // Glossy off leaves the diffuse base alone, the plain Lambertian albedo: the coat's
    // reflection and the (1 - F) it takes from the base are one term, removed together.
    Vec3f f = schlickFresnel(m.reflectance, std::max(0.f, dot(n, wo)));
    p.diffuseWeight = sp.albedo * (Vec3f(1.f) - f);
    p.specularWeight = f;
  }

  // The beam's width at the hit: the scale at which rays leaving it start.
  const float footprint = BeamWidth(ray, diff).at(hit.t);
  p.diffuse = maxComponent(p.diffuseWeight) > 0;
  if (p.diffuse) {
    if (effects_.anyShadows()) directRays(hit, n, footprint, stream, owner, rays, counters);
    if (effects_.ambientOcclusion) ambientRays(hit, n, footprint, stream, owner, rays, counters);
  }
  p.endRay = uint32_t(rays.entries.size());
  const bool reflects = (m.type == MaterialType::Mirror && effects_.mirror) ||
                        (m.type == MaterialType::Schlick && effects_.glossy);
  p.reflects = reflects && maxComponent(p.specularWeight) > 0 && depth < settings_.maxDepth;
  if (p.reflects) {
    Ray r;
    r.direction = reflect(ray.direction, n);
    r.origin = leaveSurface(hit, r.direction);
    const uint64_t start = cycleCount();
    const RayDifferential rd = reflectedDifferential(ray, diff, hit.t, n, footprint);
    p.reflected = radiance(r, rd, stream, counters, depth + 1);
    if (depth == 0) counters.effectCycles[size_t(EffectTimer::Reflection)] += cycleCount() - start;
  }
  return p;
}

Vec3f Integrator::finish(const PendingShade& p, const OcclusionRays& rays) const {
  if (!p.hit) return scene_.settings.background;
  Vec3f color(0.f);
  if (p.diffuse) {
    if (effects_.anyShadows()) color += directSum(p, rays);
    if (effects_.ambientOcclusion) color += ambientSum(p, rays);
  }
  if (p.reflects) color += p.specularWeight * p.reflected;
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

void Integrator::directRays(const SurfaceHit& hit, Vec3f n, float footprint, SampleStream& stream, uint32_t owner,
                            OcclusionRays& rays, ThreadCounters& counters) const {
  if (effects_.softShadows && settings_.shadowRaysPerLight > 0) {
    const uint64_t start = cycleCount();
    const int count = shadowGridX_ * shadowGridY_;
    for (size_t l = 0; l < scene_.quadLights.size(); ++l) {
      const QuadLight& light = scene_.quadLights[l];
      if (!lightEmits(light)) continue;  // adds nothing: no rays
      const Vec3f ln = light.normal();
      // The area-light pair: neighbouring samples one stratum apart on the light.
      const RayDifferential shadowDiff =
          areaLightDifferential(footprint, light.edge0 / float(shadowGridX_), light.edge1 / float(shadowGridY_));
      for (int s = 0; s < count; ++s) {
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
        OcclusionRays::Entry& e = rays.add(RayType::AreaShadow, uint32_t(l), uint32_t(s), owner);
        e.ray.origin = leaveSurface(hit, wi);
        e.ray.direction = y - e.ray.origin;
        e.ray.tMax = 1 - 1e-4f;
        e.diff = shadowDiff;
        e.weight = cosSurface * cosLight / dist2;
      }
    }
    counters.effectCycles[size_t(EffectTimer::SoftShadows)] += cycleCount() - start;
  }
  if (effects_.hardShadows) {
    const uint64_t start = cycleCount();
    RayDifferential shadowDiff;  // towards a point: the footprint alone
    shadowDiff.originScale = footprint;
    for (size_t l = 0; l < scene_.pointLights.size(); ++l) {
      const PointLight& light = scene_.pointLights[l];
      if (!lightEmits(light)) continue;
      Vec3f toLight = light.position - hit.position;
      const float dist2 = dot(toLight, toLight);
      if (!(dist2 > 0)) continue;
      const Vec3f wi = toLight / std::sqrt(dist2);
      const float cosSurface = dot(n, wi);
      if (cosSurface <= 0 || dot(hit.geometricNormal, wi) <= 0) continue;
      OcclusionRays::Entry& e = rays.add(RayType::PointShadow, uint32_t(l), 0, owner);
      e.ray.origin = leaveSurface(hit, wi);
      e.ray.direction = light.position - e.ray.origin;
      e.ray.tMax = 1 - 1e-4f;
      e.diff = shadowDiff;
      e.weight = cosSurface / dist2;
    }
    counters.effectCycles[size_t(EffectTimer::HardShadows)] += cycleCount() - start;
  }
}

Vec3f Integrator::directSum(const PendingShade& p, const OcclusionRays& rays) const {
  const Vec3f f = p.diffuseWeight * (1 / kPi);  // Lambertian BRDF
  Vec3f sum(0.f);
  // The area lights' terms, light by light (the rays were made in light order), then the point
  // lights': the sums of shading each ray as it was made.
  const int count = shadowGridX_ * shadowGridY_;
  uint32_t i = p.firstRay;
  const auto& e = rays.entries;
  while (i < p.endRay && e[i].type == RayType::AreaShadow) {
    const QuadLight& light = scene_.quadLights[e[i].group];
    Vec3f lightSum(0.f);
    for (const uint32_t l = e[i].group; i < p.endRay && e[i].type == RayType::AreaShadow && e[i].group == l; ++i)
      if (!e[i].blocked) lightSum += light.radiance * e[i].weight;
    sum += lightSum * (light.area() / count);
  }
  for (; i < p.endRay && e[i].type == RayType::PointShadow; ++i)
    if (!e[i].blocked) sum += scene_.pointLights[e[i].group].intensity * e[i].weight;
  return sum * f;
}

void Integrator::ambientRays(const SurfaceHit& hit, Vec3f n, float footprint, SampleStream& stream, uint32_t owner,
                             OcclusionRays& rays, ThreadCounters& counters) const {
  const uint64_t start = cycleCount();
  const int count = settings_.aoRays;
  for (int s = 0; s < count; ++s) {
    const float u1 = stream.next(), u2 = stream.next();
    Vec3f w = cosineHemisphere(n, u1, u2);
    if (dot(w, hit.geometricNormal) <= 0) continue;
    OcclusionRays::Entry& e = rays.add(RayType::AmbientOcclusion, 0, uint32_t(s), owner);
    e.ray.origin = leaveSurface(hit, w);
    e.ray.direction = w;
    e.diff = hemisphereDifferential(footprint, w, count);
  }
  counters.effectCycles[size_t(EffectTimer::AmbientOcclusion)] += cycleCount() - start;
}

Vec3f Integrator::ambientSum(const PendingShade& p, const OcclusionRays& rays) const {
  // Diffuse reflection of a uniform sky of radiance B: albedo * B * (visible fraction, cosine
  // weighted), estimated with cosine-distributed rays.
  const int count = settings_.aoRays;
  if (count <= 0) return Vec3f(0.f);  // 0 rays: no ambient occlusion term
  int visible = 0;
  for (uint32_t i = p.firstRay; i < p.endRay; ++i)
    if (rays.entries[i].type == RayType::AmbientOcclusion && !rays.entries[i].blocked) ++visible;
  return p.diffuseWeight * scene_.settings.background * (float(visible) / count);
}

void Integrator::traceOcclusion(OcclusionRays& rays, ThreadCounters& counters) const {
  const size_t n = rays.entries.size();
  if (n == 0) return;
  std::vector<unsigned __int128>& order = rays.order;
  order.resize(n);
  for (uint32_t i = 0; i < n; ++i) order[i] = rays.entries[i].key(i);
  std::sort(order.begin(), order.end());
  const auto entryAt = [&](size_t k) -> OcclusionRays::Entry& { return rays.entries[uint32_t(order[k])]; };
  if (rays.packetCapacity < n) {
    rays.packetRays.resize(n);
    rays.packetDiffs.resize(n);
    rays.packetBlocked = std::make_unique<bool[]>(n);
    rays.packetCapacity = n;
  }
  // A ray type at a time: each is counted and timed as its own effect.
  for (size_t first = 0; first < n;) {
    const RayType type = entryAt(first).type;
    size_t end = first;
    for (; end < n && entryAt(end).type == type; ++end) {
      rays.packetRays[end - first] = entryAt(end).ray;
      rays.packetDiffs[end - first] = entryAt(end).diff;
    }
    const int count = int(end - first);
    counters.rays[size_t(type)] += uint64_t(count);
    const RayTypeLabel label(type);  // for engines that count their traversal per ray type
    const uint64_t cycles = timeQuery(counters, [&] {
      accel_.occludedPacket(rays.packetRays.data(), rays.packetDiffs.data(), count, rays.packetBlocked.get());
    });
    const EffectTimer effect = type == RayType::AreaShadow    ? EffectTimer::SoftShadows
                               : type == RayType::PointShadow ? EffectTimer::HardShadows
                                                              : EffectTimer::AmbientOcclusion;
    counters.effectCycles[size_t(effect)] += cycles;
    for (size_t k = first; k < end; ++k) entryAt(k).blocked = rays.packetBlocked[k - first];
    first = end;
  }
}

}  // namespace razor
