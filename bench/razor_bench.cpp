// Google Benchmark microbenchmarks (`make bench`): ray/triangle, grid intersection, kD-tree
// build and a whole frame. Speed is measured here, never in tests.
#include <benchmark/benchmark.h>

#include <random>

#include "razor/geometry/planar.h"
#include "razor/intersect/grid_intersect.h"
#include "razor/intersect/triangle.h"
#include "razor/render/renderer.h"
#include "razor/scene/generators.h"

using namespace razor;

namespace {

std::vector<Ray> randomRaysAt(Vec3f target, float spread, int n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<Ray> rays(n);
  for (Ray& r : rays) {
    r.origin = target + Vec3f(u(rng), u(rng), 3);
    r.direction = Vec3f(u(rng) * spread, u(rng) * spread, -1);
  }
  return rays;
}

// One bilinear patch tessellated into an 8 x 8 grid, in a store of its own.
GridStore singleGrid() {
  Transform identity;
  PlanarPatch patch;
  patch.p = {Vec3f(-1, -1, 0), Vec3f(1, -1, 0), Vec3f(1, 1, 0.3f), Vec3f(-1, 1, 0)};
  patch.n = {Vec3f(0, 0, 1), Vec3f(0, 0, 1), Vec3f(0, 0, 1), Vec3f(0, 0, 1)};
  patch.uv = {Vec2f{0, 0}, Vec2f{1, 0}, Vec2f{1, 1}, Vec2f{0, 1}};
  patch.vertex = {0, 1, 2, 3};
  patch.world = patch.p;
  patch.toWorld = &identity;
  PatchRates rates = planarRates(patch, [](const Bounds3f&) { return 0.25f; });
  GridStore store;
  store.grids.resize(1);
  store.grids[0].nu = uint16_t(rates.nu);
  store.grids[0].nv = uint16_t(rates.nv);
  store.positions.resize(store.grids[0].vertexCount());
  store.normals.resize(store.positions.size());
  store.uvs.resize(store.positions.size());
  store.bvh.resize(GridStore::bvhNodeCount(rates.nu, rates.nv));
  static Transform keepAlive;
  patch.toWorld = &keepAlive;
  tessellatePlanarGrid(patch, rates, subPatchOfGrid(rates, 0), &store, 0);
  return store;
}

}  // namespace

static void BM_RayTriangle(benchmark::State& state) {
  auto rays = randomRaysAt(Vec3f(0.f), 0.2f, 1024, 1);
  const Vec3f a(-1, -1, 0), b(1, -1, 0), c(0, 1, 0);
  size_t i = 0, hits = 0;
  for (auto _ : state) {
    const Ray& r = rays[i++ & 1023];
    WatertightRay w(r);
    TriangleHit h;
    hits += intersectTriangle(w, a, b, c, 0, kInfinity, &h);
  }
  benchmark::DoNotOptimize(hits);
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_RayTriangle);

static void BM_GridIntersect(benchmark::State& state) {
  GridStore store = singleGrid();
  auto rays = randomRaysAt(Vec3f(0.f), 0.3f, 1024, 2);
  size_t i = 0, hits = 0;
  for (auto _ : state) {
    const Ray& r = rays[i++ & 1023];
    GridHit h;
    hits += intersectGrid(store, 0, r, WatertightRay(r), reciprocal(r.direction), &h);
  }
  benchmark::DoNotOptimize(hits);
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_GridIntersect);


static void BM_WholeFrame(benchmark::State& state) {
  Scene scene = generateScene("courtyard", {1, 1});
  RenderOptions options;
  options.threads = 1;
  options.quality = "fast";
  options.width = options.height = 128;
  Renderer renderer(scene, options);
  uint64_t rays = 0;
  for (auto _ : state) rays += renderer.render(0).stats.counters.totalRays();
  state.counters["rays/s"] = benchmark::Counter(double(rays), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_WholeFrame)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
