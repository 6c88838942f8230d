#include "razor/intersect/triangle.h"
#include "razor/intersect/triangle_packet.h"

#include <gtest/gtest.h>

#include <bit>
#include <random>
#include <tuple>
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

// The packet test of one triangle, the same in every lane, for every lane of `packet` within
// (0, infinity): the lanes that hit, and their t in *tOut.
template <int W>
typename Lanes<W>::Mask packetHits(const WatertightRays<W>& packet, const Tri& tri, typename Lanes<W>::F* tOut) {
  using L = Lanes<W>;
  typename L::F p[3][3];
  for (int a = 0; a < 3; ++a)
    for (int k = 0; k < W; ++k) p[0][a][k] = tri.a[a], p[1][a][k] = tri.b[a], p[2][a][k] = tri.c[a];
  const ShearedVertex<W> s0 = shear(packet, p[0]), s1 = shear(packet, p[1]), s2 = shear(packet, p[2]);
  typename L::F b0{}, b1{}, b2{}, tMin{}, tMax{};
  for (int k = 0; k < W; ++k) tMin[k] = 0, tMax[k] = kInfinity;
  const typename L::Mask all = (1u << W) - 1;
  return intersectTriangles<W>(packet, p[0], p[1], p[2], s0, s1, s2, tMin, tMax, all, tOut, &b0, &b1, &b2);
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

// The same with the triangle's coplanar neighbours around it (a flat fan) and directions down to
// 1e-7 off the plane, near the origin and far from it: a ray leaving the plane meets no
// neighbour either (its edge functions are unreliable there, its t is not).
TEST(WatertightTriangle, RaysStartingOnAFlatFanHitNoneOfIt) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1, 1);
  for (Vec3f offset : {Vec3f(0.f), Vec3f(1024, 0, -2048)}) {
    std::vector<Tri> fan;
    for (const Tri& t : squareFan(Vec3f(0.f))) {
      auto toXZ = [&](Vec3f p) { return Vec3f(p.x, 0, p.y) * 4.f + offset; };  // the fan in y = 0
      fan.push_back({toXZ(t.a), toXZ(t.b), toXZ(t.c)});
    }
    int selfHits = 0;
    for (int i = 0; i < 20000; ++i) {
      Ray r;
      r.origin = offset + Vec3f(u(rng) * 3, 0, u(rng) * 3);
      const float lift = i % 3 == 0 ? 1.f : i % 3 == 1 ? 1e-4f : 1e-7f;
      r.direction = Vec3f(u(rng), u(rng) * lift, u(rng));
      selfHits += countHits(fan, r) > 0;
    }
    EXPECT_EQ(selfHits, 0) << "offset " << offset.x;
  }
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

// A ridge of two nearly flat strips (each falling 2^-16 over 0.25: the silhouette of a finely
// tessellated surface seen from afar) about 180 away from the rays' origins, which run level
// just under the ridge line, the whole turned so that the ridge's sideways and upward directions
// both mix into the test's sheared axes (all coordinates exact floats). Each line crosses the
// surface once on each side, at a grazing angle. The error bound that guards rays starting on a
// triangle grows with the distance over the projected area (-> 0 at grazing): applied to every
// triangle it dropped both crossings, and where the two sides differ one of them, so a ray that
// entered a closed surface there never left it. Scalar and packet tests alike.
TEST(WatertightTriangle, GrazingCrossingsFarFromTheOriginAreKept) {
  constexpr float kRidge = 128, kHalf = 0.25f, kWidth = 0.0625f, kDrop = -0x1p-16f;
  // along (1, 1, 0), sideways (1, -1, 1), up (1, -1, -2): orthogonal, exact in float.
  auto at = [](float along, float side, float up) {
    return Vec3f(along + side + up, along - side - up, side - 2 * up);
  };
  std::vector<Tri> ridge;
  for (float s : {-1.f, 1.f}) {
    ridge.push_back({at(kRidge, -kWidth, 0), at(kRidge + s * kHalf, -kWidth, kDrop), at(kRidge + s * kHalf, kWidth, kDrop)});
    ridge.push_back({at(kRidge, -kWidth, 0), at(kRidge + s * kHalf, kWidth, kDrop), at(kRidge, kWidth, 0)});
  }
  constexpr int W = 8;
  using L = Lanes<W>;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0, 1);
  std::uniform_int_distribution<int> sideways(-30, 30);
  int scalarWrong = 0, packetWrong = 0, rays = 0;
  for (int i = 0; i < 4000; i += W) {
    WatertightRays<W> packet;
    for (int k = 0; k < W; ++k) {
      Ray r;
      r.origin = at(0, float(sideways(rng)) / 1024, kDrop * (0.1f + 0.8f * u(rng)));  // 10-90% of the drop below
      r.direction = normalize(Vec3f(1, 1, 0));
      packet.set(k, WatertightRay(r));
      scalarWrong += countHits(ridge, r) != 2;
      ++rays;
    }
    int hitsPerLane[W] = {};
    for (const Tri& t : ridge) {
      typename L::F tOut{};
      const typename L::Mask hit = packetHits<W>(packet, t, &tOut);
      for (int k = 0; k < W; ++k) hitsPerLane[k] += (hit >> k) & 1;
    }
    for (int k = 0; k < W; ++k) packetWrong += hitsPerLane[k] != 2;
  }
  EXPECT_EQ(scalarWrong, 0) << "of " << rays << " lines under the ridge did not cross it twice";
  EXPECT_EQ(packetWrong, 0) << "of " << rays << " lines under the ridge did not cross it twice";
}

// The float error bound on t (pbrt-v4 6.8.4) grows with the vertices' spread in depth over det,
// so it rejected true hits on slivers seen almost edge-on from close by: the verifier's sweep at
// 1e6 rays found a ray from inside a 1e-2-thick box with no way out through its side face (this
// micro-triangle, 0.0041 ahead, bound 0.0050). Where the bound cannot tell, the plane is looked
// at in double. Scalar and packet tests alike.
TEST(WatertightTriangle, ASliverSeenAlmostEdgeOnFromCloseByIsHit) {
  const Tri sliver{{-0x1.4032bep-1f, -0x1.447b28p+0f, 0x1.8d06fap-5f},
                   {0x1.3403dap-2f, -0x1.e2bf54p-1f, -0x1.259722p-3f},
                   {0x1.365402p-2f, -0x1.e31b8cp-1f, -0x1.11b11ap-3f}};
  const Ray ray{{0x1.3147f4p-3f, -0x1.fe32b4p-1f, -0x1.bcca52p-4f}, {0x1.78d7b4p-1f, 0x1.f89e54p-4f, 0x1.54d0aap-1f}};
  WatertightRay w(ray);
  TriangleHit h;
  ASSERT_TRUE(intersectTriangle(w, sliver.a, sliver.b, sliver.c, 0, kInfinity, &h));
  EXPECT_NEAR(h.t, 0.0040766, 1e-6);
  constexpr int W = 8;
  using L = Lanes<W>;
  WatertightRays<W> packet;
  for (int k = 0; k < W; ++k) packet.set(k, w);
  typename L::F tOut{};
  EXPECT_EQ(packetHits<W>(packet, sliver, &tOut), typename L::Mask((1u << W) - 1));
  EXPECT_EQ(tOut[3], h.t);
}

// The guard beside it: slivers 2 long and 2^-7 high in random frames, met at 1 degree from their
// plane from 1e-4 in front (hit), and left from a point put on them in float (never hit).
TEST(WatertightTriangle, SliversAreHitFromInFrontAndNeverByRaysLeavingThem) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0, 1);
  constexpr int W = 8;
  using L = Lanes<W>;
  int missed = 0, selfHits = 0, packetDisagrees = 0, trials = 0;
  for (int i = 0; i < 2000; ++i) {
    // A random frame (Gram-Schmidt of random vectors) and place, so no axis lines up.
    auto randomUnit = [&] { return normalize(Vec3f(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f)); };
    const Vec3f x = randomUnit(), yRaw = randomUnit();
    const Vec3f y = normalize(yRaw - x * dot(yRaw, x)), z = cross(x, y);
    const Vec3f centre(u(rng), u(rng), u(rng));
    auto at = [&](float a, float b, float c) { return centre + x * a + y * b + z * c; };
    const float h = 0x1p-7f;
    const Tri sliver{at(-1, 0, 0), at(1, 0, 0), at(1, h, 0)};
    // Aimed at an interior point, from 1e-4 in front of the plane (far beyond float rounding).
    const float s = -0.6f + 1.4f * u(rng);
    const Vec3f target = at(s, 0.5f * h * (s + 1) * (0.2f + 0.6f * u(rng)), 0);
    const Vec3f d = normalize(x * 0.9998f + z * -0.02f);
    Ray in{target - d * (1e-4f / 0.02f), d};
    // And a ray leaving the sliver from that point as a hit there would give it, rounded to float.
    Ray out{target, normalize(x * 0.9998f + z * 0.02f)};
    for (const Ray* r : {&in, &out}) {
      const bool hit = countHits({sliver}, *r) == 1;
      (r == &in ? missed : selfHits) += r == &in ? !hit : hit;
      WatertightRays<W> packet;
      for (int k = 0; k < W; ++k) packet.set(k, WatertightRay(*r));
      typename L::F tOut{};
      const typename L::Mask all = (1u << W) - 1;
      packetDisagrees += packetHits<W>(packet, sliver, &tOut) != (hit ? all : 0);
    }
    ++trials;
  }
  EXPECT_EQ(missed, 0) << "of " << trials << " rays from 1e-4 in front of a sliver missed it";
  EXPECT_EQ(selfHits, 0) << "of " << trials << " rays leaving a sliver hit it";
  EXPECT_EQ(packetDisagrees, 0);
}


// WatertightRays::set from directions (the packets' setup, all lanes at once) gives every lane
// the bits of the scalar WatertightRay: each axis the largest, ties, signs, zeros, negative zero.
TEST(WatertightTriangle, LaneWiseShearsAreTheScalarOnes) {
  constexpr int W = 8;
  using L = Lanes<W>;
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1, 1);
  const float special[] = {0.f, -0.f, 1.f, -1.f, 0.5f, -0.5f};
  std::uniform_int_distribution<int> pick(0, 5), coin(0, 3);
  for (int round = 0; round < 500; ++round) {
    const int count = 1 + round % W;
    Ray rays[W];
    typename L::F o[3]{}, d[3]{};
    for (int k = 0; k < count; ++k) {
      Vec3f dir;
      for (int a = 0; a < 3; ++a) dir[a] = coin(rng) == 0 ? special[pick(rng)] : u(rng);
      if (dir == Vec3f(0.f)) dir.y = -1;
      rays[k].origin = Vec3f(u(rng), u(rng), u(rng)) * 100.f;
      rays[k].direction = dir;
      for (int a = 0; a < 3; ++a) o[a][k] = rays[k].origin[a], d[a][k] = dir[a];
    }
    WatertightRays<W> byLane, atOnce;
    for (int k = 0; k < count; ++k) byLane.set(k, WatertightRay(rays[k]));
    atOnce.set(o, d, count);
    ASSERT_EQ(atOnce.uniform, byLane.uniform);
    for (int k = 0; k < count; ++k) {
      const WatertightRay &a = atOnce.lane[k], &b = byLane.lane[k];
      ASSERT_EQ(std::tie(a.kx, a.ky, a.kz), std::tie(b.kx, b.ky, b.kz)) << "round " << round << " lane " << k;
      ASSERT_EQ(std::bit_cast<uint32_t>(a.sx), std::bit_cast<uint32_t>(b.sx));
      ASSERT_EQ(std::bit_cast<uint32_t>(a.sy), std::bit_cast<uint32_t>(b.sy));
      ASSERT_EQ(std::bit_cast<uint32_t>(a.sz), std::bit_cast<uint32_t>(b.sz));
      for (auto [x, y] : {std::pair{atOnce.kxIs0, byLane.kxIs0}, {atOnce.kxIs1, byLane.kxIs1}, {atOnce.kyIs0, byLane.kyIs0},
                          {atOnce.kyIs1, byLane.kyIs1}, {atOnce.kzIs0, byLane.kzIs0}, {atOnce.kzIs1, byLane.kzIs1}})
        ASSERT_EQ(x[k], y[k]);
      ASSERT_EQ(std::bit_cast<uint32_t>(atOnce.sx[k]), std::bit_cast<uint32_t>(byLane.sx[k]));
    }
    for (int k = count; k < W; ++k) ASSERT_EQ(atOnce.sz[k], 0.f) << "unused lanes are cleared";
  }
}

}  // namespace razor
