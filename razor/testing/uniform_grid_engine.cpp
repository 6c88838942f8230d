#include "razor/testing/uniform_grid_engine.h"

#include <tbb/parallel_for.h>

#include "razor/core/stats.h"

namespace razor {

namespace {

struct PatchRef {
  uint32_t node, patch;
  const CatmullClarkMesh* surface;  // null: a planar patch of the mesh
};

}  // namespace

const CatmullClarkMesh* UniformGridEngine::catmullClark(const Scene& scene, int mesh) {
  const Mesh& m = scene.meshes[mesh];
  if (m.scheme != SubdivisionScheme::CatmullClark) return nullptr;
  if (catmullClark_.size() < scene.meshes.size()) catmullClark_.resize(scene.meshes.size());
  if (!catmullClark_[mesh]) catmullClark_[mesh] = std::make_unique<CatmullClarkMesh>(m);
  else catmullClark_[mesh]->setPositions(m.positions);  // the frame's (deformed) cage
  return catmullClark_[mesh].get();
}

void UniformGridEngine::build(const Scene& scene, const GridBuildSettings& settings) {
  Stopwatch clock;
  store_.clear();
  stats_ = {};

  // Every base patch instance of the frame, and its tessellation rates.
  std::vector<const CatmullClarkMesh*> surfaces(scene.meshes.size());
  for (size_t m = 0; m < scene.meshes.size(); ++m) surfaces[m] = catmullClark(scene, int(m));
  std::vector<PatchRef> refs;
  for (uint32_t n = 0; n < scene.nodes.size(); ++n) {
    const int mesh = scene.nodes[n].mesh;
    if (mesh < 0) continue;
    const CatmullClarkMesh* surface = surfaces[mesh];
    const uint32_t count = surface ? uint32_t(surface->patchCount()) : uint32_t(scene.meshes[mesh].patches.size());
    for (uint32_t p = 0; p < count; ++p) refs.push_back({n, p, surface});
  }
  auto displacementOf = [&](const PatchRef& r) -> const Displacement* {
    const Material& material = scene.materials[scene.meshes[scene.nodes[r.node].mesh].material];
    const bool displaced = settings.displacement && material.displacement.kind != Displacement::Kind::None;
    return displaced ? &material.displacement : nullptr;
  };
  auto patchOf = [&](const PatchRef& r) {
    const SceneNode& node = scene.nodes[r.node];
    const Mesh& mesh = scene.meshes[node.mesh];
    PlanarPatch patch = PlanarPatch::fromMesh(mesh, mesh.patches[r.patch], node.world, scene.materials[mesh.material]);
    patch.displacement = displacementOf(r);
    return patch;
  };
  std::vector<PatchRates> rates(refs.size());
  tbb::parallel_for(size_t(0), refs.size(), [&](size_t i) {
    const PatchRef& r = refs[i];
    rates[i] = r.surface ? catmullClarkRates(*r.surface, int(r.patch), scene.nodes[r.node].world, settings.edgeTarget)
                         : planarRates(patchOf(r), settings.edgeTarget);
  });

  // Grids, vertices and BVH nodes laid out per patch, then filled in parallel.
  const std::vector<uint32_t> firstGrid = layoutGrids(rates, &store_);
  tbb::parallel_for(size_t(0), refs.size(), [&](size_t i) {
    const PatchRef& r = refs[i];
    const SceneNode& node = scene.nodes[r.node];
    const int material = scene.meshes[node.mesh].material;
    if (r.surface) {
      const Displacement* displacement = displacementOf(r);
      for (uint32_t g = firstGrid[i]; g < firstGrid[i + 1]; ++g) {
        store_.grids[g].material = material;
        tessellateCatmullClarkGrid(*r.surface, int(r.patch), node.world, rates[i],
                                   subPatchOfGrid(rates[i], int(g - firstGrid[i])), &store_, g, displacement);
      }
      return;
    }
    const PlanarPatch patch = patchOf(r);
    for (uint32_t g = firstGrid[i]; g < firstGrid[i + 1]; ++g) {
      store_.grids[g].material = material;
      tessellatePlanarGrid(patch, rates[i], subPatchOfGrid(rates[i], int(g - firstGrid[i])), &store_, g);
    }
  });
  stats_.basePatches = refs.size();
  for (const PatchRef& r : refs) stats_.catmullClarkPatches += r.surface != nullptr;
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
    if (store_.intersect(g, ray, wray, invDir, &h) && h.t < best.t) best = h;
    return best.valid() ? best.t : kInfinity;
  });
  if (!best.valid()) return false;
  *out = surfaceHit(best);
  return true;
}

bool UniformGridEngine::occluded(const Ray& ray, const RayDifferential&) const {
  const Vec3f invDir = reciprocal(ray.direction);
  const WatertightRay wray(ray);
  return tree_.occluded(ray, invDir, [&](uint32_t g) { return store_.occluded(g, ray, wray, invDir); });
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
