#include "razor/intersect/triangle.h"
#include "razor/testing/kdtree.h"

#include <gtest/gtest.h>

#include <random>

#include "razor/testing/uniform_grid_engine.h"

namespace razor {

namespace {

// A scene of random, overlapping, differently sized quads (some degenerate) in a few nodes.
Scene randomQuadScene(uint32_t seed, int quads) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> pos(-10, 10), size(0.05f, 3), unit(-1, 1);
  Scene scene;
  scene.addMaterial(Material{});
  for (int node = 0; node < 3; ++node) {
    Mesh m;
    m.name = "random" + std::to_string(node);
    for (int q = 0; q < quads; ++q) {
      Vec3f c(pos(rng), pos(rng), pos(rng));
      Vec3f a = normalize(Vec3f(unit(rng), unit(rng), unit(rng))) * size(rng);
      Vec3f b = normalize(Vec3f(unit(rng), unit(rng), unit(rng))) * size(rng);
      const int base = int(m.restPositions.size());
      m.restPositions.insert(m.restPositions.end(), {c, c + a, c + a + b + a * unit(rng) * 0.3f, c + b});
      m.faceVertexCounts.push_back(4);
      for (int k = 0; k < 4; ++k) m.faceVertexIndices.push_back(base + k);
    }
    int mesh = scene.addMesh(m);
    scene.addNode(Scene::kRoot, m.name, Transform::rotate(40.f * node, {0, 1, 1}) * Transform::translate({node * 3.f, 0, 0}), mesh);
  }
  scene.updateWorld();
  return scene;
}

// The closest hit over every triangle of every grid, without any acceleration structure.
float bruteForce(const GridStore& store, const Ray& ray) {
  float best = ray.tMax;
  bool found = false;
  WatertightRay w(ray);
  for (const Grid& g : store.grids) {
    const Vec3f* p = &store.positions[g.firstVertex];
    const int row = g.nu + 1;
    for (int v = 0; v < g.nv; ++v)
      for (int u = 0; u < g.nu; ++u) {
        const int i = v * row + u;
        TriangleHit h;
        if (intersectTriangle(w, p[i], p[i + 1], p[i + row + 1], ray.tMin, best, &h)) { best = h.t; found = true; }
        if (intersectTriangle(w, p[i], p[i + row + 1], p[i + row], ray.tMin, best, &h)) { best = h.t; found = true; }
      }
  }
  return found ? best : kInfinity;
}

}  // namespace

TEST(KdTree, EveryHitEqualsBruteForceOnRandomScenes) {
  for (uint32_t seed : {1u, 2u, 3u}) {
    Scene scene = randomQuadScene(seed, 150);
    UniformGridEngine engine;
    GridBuildSettings settings;
    settings.edgeTarget = [](const Bounds3f&) { return 0.4f; };
    engine.build(scene, settings);
    ASSERT_GT(engine.tree().stats().nodes, 100u);
    std::mt19937 rng(seed * 7);
    std::uniform_real_distribution<float> u(-1, 1);
    int hits = 0;
    for (int i = 0; i < 3000; ++i) {
      Ray ray;
      ray.origin = Vec3f(u(rng), u(rng), u(rng)) * 14.f;
      ray.direction = Vec3f(u(rng), u(rng), u(rng));
      if (i % 10 == 0) ray.direction = Vec3f(0, 0, u(rng) < 0 ? -1.f : 1.f);  // axis-parallel rays
      if (i % 3 == 0) ray.tMax = 5 + 10 * std::abs(u(rng));
      SurfaceHit hit;
      const bool found = engine.intersect(ray, {}, &hit);
      const float expected = bruteForce(engine.grids(), ray);
      ASSERT_EQ(found, expected < kInfinity) << "ray " << i;
      if (found) {
        EXPECT_EQ(hit.t, expected) << "ray " << i;
        ++hits;
      }
      EXPECT_EQ(engine.occluded(ray, {}), found) << "ray " << i;
    }
    EXPECT_GT(hits, 300);  // the test must exercise hits, not only misses
  }
}

TEST(KdTree, EmptyAndDegenerateInputsBuild) {
  KdTree tree;
  tree.build({});
  Ray r{{0, 0, 0}, {1, 0, 0}};
  EXPECT_FALSE(tree.occluded(r, reciprocal(r.direction), [](uint32_t) { return true; }));
  // Identical boxes (duplicated geometry), flat boxes and NaN boxes.
  std::vector<Bounds3f> boxes(50, Bounds3f({0, 0, 0}, {1, 1, 1}));
  boxes.push_back(Bounds3f({2, 0, 0}, {2, 1, 1}));
  boxes.push_back(Bounds3f({NAN, 0, 0}, {1, 1, 1}));
  tree.build(boxes);
  EXPECT_GT(tree.stats().leaves, 0u);
  Ray hit{{-1, 0.5f, 0.5f}, {1, 0, 0}};
  int visited = 0;
  tree.intersect(hit, reciprocal(hit.direction), [&](uint32_t p, float) {
    EXPECT_NE(p, 51u);  // the NaN box is never offered
    ++visited;
    return kInfinity;
  });
  EXPECT_GE(visited, 51);  // every duplicate and the flat box at x = 2
}

TEST(KdTree, SahCostBeatsASingleLeaf) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0, 100);
  std::vector<Bounds3f> boxes(2000);
  for (Bounds3f& b : boxes) {
    Vec3f p(u(rng), u(rng), u(rng));
    b = Bounds3f(p, p + Vec3f(1.f));
  }
  KdTree tree;
  KdBuildSettings settings;
  tree.build(boxes, settings);
  EXPECT_LT(tree.stats().sahCost, 0.05 * settings.intersectionCost * boxes.size());
}

}  // namespace razor
