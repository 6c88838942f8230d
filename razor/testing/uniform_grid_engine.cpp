#include "razor/intersect/grid_intersect.h"
#include "razor/testing/uniform_grid_engine.h"

#include <tbb/parallel_for.h>

#include "razor/core/stats.h"

namespace razor {

void UniformGridEngine::build(const Scene& scene, const GridBuildSettings& settings) {
  Stopwatch clock;
  store_.clear();
  stats_ = {};

  // Every base patch instance of the frame (geometry/scene_patches.h), and its rates.
  const std::vector<ScenePatch> refs = scenePatches(scene, catmullClark_.surfaces(scene));
  std::vector<PatchRates> rates(refs.size());
  tbb::parallel_for(size_t(0), refs.size(), [&](size_t i) {
    rates[i] = uniformRates(scene, refs[i], settings.edgeTarget, settings.displacement);
  });

  // Grids, vertices and BVH nodes laid out per patch, then filled in parallel.
  const std::vector<uint32_t> firstGrid = layoutGrids(rates, &store_);
  tbb::parallel_for(size_t(0), refs.size(), [&](size_t i) {
    tessellateUniformPatch(scene, refs[i], rates[i], firstGrid[i], settings.displacement, &store_);
  });
  stats_.basePatches = refs.size();
  for (const ScenePatch& r : refs) stats_.catmullClarkPatches += r.surface != nullptr;
  stats_.grids = store_.grids.size();
  stats_.micropolygons = store_.micropolygonCount();
  stats_.vertices = store_.positions.size();
  stats_.secondsTessellate = clock.seconds();

  Stopwatch treeClock;
  std::vector<Bounds3f> boxes(store_.grids.size());
  for (size_t g = 0; g < boxes.size(); ++g) boxes[g] = store_.grids[g].bounds;
  tree_.build(boxes);
  stats_.secondsTree = treeClock.seconds();
}

bool UniformGridEngine::intersect(const Ray& ray, const RayDifferential&, SurfaceHit* out) const {
  const Vec3f invDir = reciprocal(ray.direction);
  const WatertightRay wray(ray);
  GridHit best;
  best.t = ray.tMax;
  tree_.intersect(ray, invDir, [&](uint32_t g, float tMax) {
    GridHit h = best;
    h.t = std::min(h.t, tMax);
    if (intersectGrid(store_, g, ray, wray, invDir, &h) && h.t < best.t) best = h;
    return best.valid() ? best.t : kInfinity;
  });
  if (!best.valid()) return false;
  *out = surfaceHit(best);
  return true;
}

bool UniformGridEngine::occluded(const Ray& ray, const RayDifferential&) const {
  const Vec3f invDir = reciprocal(ray.direction);
  const WatertightRay wray(ray);
  return tree_.occluded(ray, invDir, [&](uint32_t g) { return occludedGrid(store_, g, ray, wray, invDir); });
}

SurfaceHit UniformGridEngine::surfaceHit(const GridHit& h) const {
  const Grid& grid = store_.grids[h.grid];
  uint32_t v[3];
  h.vertices(grid, v);
  const Vec3f* P = &store_.positions[grid.firstVertex];
  const Vec3f* N = &store_.normals[grid.firstVertex];
  const Vec2f* T = &store_.uvs[grid.firstVertex];
  SurfaceHit s;
  s.t = h.t;
  const Vec3f p0 = P[v[0]], p1 = P[v[1]], p2 = P[v[2]];
  s.position = p0 * h.b0 + p1 * h.b1 + p2 * h.b2;
  // Error of the barycentric interpolation (pbrt-v4, 6.8.5).
  s.positionError = (abs(p0 * h.b0) + abs(p1 * h.b1) + abs(p2 * h.b2)) * gamma(7);
  Vec3f ng = cross(p1 - p0, p2 - p0);
  float len = length(ng);
  s.geometricNormal = len > 0 ? ng / len : Vec3f(0, 0, 1);
  Vec3f ns = N[v[0]] * h.b0 + N[v[1]] * h.b1 + N[v[2]] * h.b2;
  float lns = length(ns);
  s.shadingNormal = lns > 0 ? ns / lns : s.geometricNormal;
  s.uv = T[v[0]] * h.b0 + T[v[1]] * h.b1 + T[v[2]] * h.b2;
  s.material = grid.material;
  return s;
}

namespace {

class UniformGridFrameEngine final : public FrameEngine {
 public:
  void beginFrame(const Scene& scene, const FrameContext& context) override {
    GridBuildSettings build;
    build.edgeTarget = context.edgeTarget;
    build.displacement = context.displacement;
    build.threads = context.threads;
    engine_.build(scene, build);
  }
  void endFrame(EngineStats* stats) override {
    const GridBuildStats& gs = engine_.buildStats();
    stats->timeTessellate = gs.secondsTessellate;
    stats->timeKdBuild = gs.secondsTree;
    stats->basePatches = gs.basePatches;
    stats->patchesBuilt = gs.basePatches;
    stats->grids = gs.grids;
    stats->micropolygons = gs.micropolygons;
    stats->gridVertices = gs.vertices;
    const KdStats& ks = engine_.tree().stats();
    stats->kdNodes = ks.nodes;
    stats->kdLeaves = ks.leaves;
    stats->kdMaxDepth = ks.maxDepth;
    stats->kdSahCost = ks.sahCost;
    stats->builtMemoryBytes = engine_.memoryBytes();
  }
  size_t memoryBytes() const override { return engine_.memoryBytes(); }
  const char* name() const override { return "eager_grids"; }
  bool intersect(const Ray& ray, const RayDifferential& diff, SurfaceHit* hit) const override {
    return engine_.intersect(ray, diff, hit);
  }
  bool occluded(const Ray& ray, const RayDifferential& diff) const override { return engine_.occluded(ray, diff); }

 private:
  UniformGridEngine engine_;
};

}  // namespace

std::unique_ptr<FrameEngine> makeUniformGridFrameEngine() { return std::make_unique<UniformGridFrameEngine>(); }

}  // namespace razor
