#include "razor/intersect/triangle.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace razor {

namespace {

struct Tri {
  Vec3f a, b, c;
};

// A closed fan of n triangles around `center` in the z = 0 plane; rim vertices on a square so
// every coordinate is a small dyadic number (rays through them are exact).
std::vector<Tri> squareFan(Vec3f center) {
  const Vec3f rim[8] = {{1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {-1, 1, 0}, {-1, 0, 0}, {-1, -1, 0}, {0, -1, 0}, {1, -1, 0}};
  std::vector<Tri> fan;
  for (int i = 0; i < 8; ++i) fan.push_back({center, center + rim[i], center + rim[(i + 1) % 8]});
  return fan;
}

int countHits(const std::vector<Tri>& tris, const Ray& ray) {
  WatertightRay w(ray);
  int hits = 0;
  for (const Tri& t : tris) {
    TriangleHit h;
    hits += intersectTriangle(w, t.a, t.b, t.c, ray.tMin, ray.tMax, &h);
  }
  return hits;
}

}  // namespace

TEST(WatertightTriangle, HitsInteriorWithCorrectBarycentrics) {
  Ray r{{0.25f, 0.25f, 1}, {0, 0, -1}};
  TriangleHit h;
  ASSERT_TRUE(intersectTriangle(WatertightRay(r), {0, 0, 0}, {1, 0, 0}, {0, 1, 0}, 0, kInfinity, &h));
  EXPECT_FLOAT_EQ(h.t, 1);
  EXPECT_NEAR(h.b0, 0.5f, 1e-6);
  EXPECT_NEAR(h.b1, 0.25f, 1e-6);
  EXPECT_NEAR(h.b2, 0.25f, 1e-6);
}

TEST(WatertightTriangle, RespectsTheRayInterval) {
  Ray r{{0.25f, 0.25f, 1}, {0, 0, -1}};
  TriangleHit h;
  WatertightRay w(r);
  EXPECT_FALSE(intersectTriangle(w, {0, 0, 0}, {1, 0, 0}, {0, 1, 0}, 0, 0.5f, &h));
  EXPECT_FALSE(intersectTriangle(w, {0, 0, 0}, {1, 0, 0}, {0, 1, 0}, 1.5f, kInfinity, &h));
  // A triangle behind the origin is not hit.
  EXPECT_FALSE(intersectTriangle(w, {0, 0, 2}, {1, 0, 2}, {0, 1, 2}, 0, kInfinity, &h));
}

TEST(WatertightTriangle, DegenerateTrianglesNeverHit) {
  Ray r{{0.f, 0.f, 1}, {0, 0, -1}};
  TriangleHit h;
  WatertightRay w(r);
  EXPECT_FALSE(intersectTriangle(w, {0, 0, 0}, {0, 0, 0}, {0, 1, 0}, 0, kInfinity, &h));
  EXPECT_FALSE(intersectTriangle(w, {-1, 0, 0}, {0, 0, 0}, {1, 0, 0}, 0, kInfinity, &h));
}

// A ray leaving a surface from a point exactly on it must not hit that surface again, also
// when the point's error bound is zero (a plane through 0) and the ray grazes the plane.
TEST(WatertightTriangle, RaysStartingOnTheTriangleDoNotHitIt) {
  const Vec3f a(-10, 0, -10), b(10, 0, -10), c(0, 0, 10);
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(-1, 1);
  int selfHits = 0;
  for (int i = 0; i < 20000; ++i) {
    Ray r;
    r.origin = Vec3f(u(rng) * 3, 0, u(rng) * 3);
    // Mostly grazing directions, both sides of the plane.
    r.direction = Vec3f(u(rng), u(rng) * (i % 2 ? 0.01f : 1.f), u(rng));
    TriangleHit h;
    selfHits += intersectTriangle(WatertightRay(r), a, b, c, 0, kInfinity, &h);
  }
  EXPECT_EQ(selfHits, 0);
}

// Rays exactly through the shared centre vertex and along every shared edge of a fan: exactly
// one triangle is hit, never none and never two. Tilted rays too, and far from the origin.
TEST(WatertightTriangle, RaysThroughSharedEdgesAndVerticesHitExactlyOnce) {
  const Vec3f directions[] = {{0, 0, -1}, {0.25f, 0.5f, -1}, {-0.5f, 0.125f, -1}, {0.75f, -0.75f, -1}, {0, 0, 1}};
  for (Vec3f offset : {Vec3f(0.f), Vec3f(1024, -2048, 512)}) {
    auto fan = squareFan(offset);
    // The centre, points on each spoke (edge) and on the rim edges' shared vertices.
    std::vector<Vec3f> targets = {offset};
    for (float s : {0.25f, 0.5f, 0.75f})
      for (Vec3f spoke : {Vec3f(1, 0, 0), Vec3f(1, 1, 0), Vec3f(0, 1, 0), Vec3f(-1, 1, 0), Vec3f(-1, 0, 0),
                          Vec3f(-1, -1, 0), Vec3f(0, -1, 0), Vec3f(1, -1, 0)})
        targets.push_back(offset + spoke * s);
    for (Vec3f target : targets)
      for (Vec3f d : directions) {
        Ray r;
        r.direction = d;
        r.origin = target - d * 4;
        EXPECT_EQ(countHits(fan, r), 1) << "target " << target.x << "," << target.y << " dir " << d.x << "," << d.y << "," << d.z;
      }
  }
}

// Random rays into a closed tetrahedron-like fan pair (a double pyramid): every ray from the
// inside hits the closed surface, at least once and at one distance.
TEST(WatertightTriangle, RaysFromInsideAClosedOctahedronNeverMiss) {
  const Vec3f v[6] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
  const int faces[8][3] = {{0, 2, 4}, {2, 1, 4}, {1, 3, 4}, {3, 0, 4}, {2, 0, 5}, {1, 2, 5}, {3, 1, 5}, {0, 3, 5}};
  std::vector<Tri> tris;
  for (auto& f : faces) tris.push_back({v[f[0]], v[f[1]], v[f[2]]});
  std::mt19937 rng(1);
  std::uniform_int_distribution<int> pick(0, 5);
  std::uniform_real_distribution<float> u(-1, 1);
  int misses = 0, doubles = 0;
  const int n = 20000;
  for (int i = 0; i < n; ++i) {
    Ray r;
    r.origin = Vec3f(u(rng), u(rng), u(rng)) * 0.1f;
    // Half of the rays aim exactly at a vertex or an edge midpoint direction.
    r.direction = i % 2 ? Vec3f(u(rng), u(rng), u(rng)) : v[pick(rng)] - r.origin;
    int h = countHits(tris, r);
    misses += h == 0;
    doubles += h > 1;
  }
  EXPECT_EQ(misses, 0);
  EXPECT_EQ(doubles, 0);
}

}  // namespace razor
