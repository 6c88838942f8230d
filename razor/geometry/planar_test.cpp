#include "razor/geometry/planar.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <random>

namespace razor {

namespace {

// A strip of quads sharing edges: vertices (i, 0, 0) and (i, 1, 0), quad i over columns i..i+1;
// the column spacing grows so that neighbours get different rates.
Mesh stripMesh(int quads) {
  Mesh m;
  m.name = "strip";
  float x = 0;
  for (int i = 0; i <= quads; ++i) {
    m.restPositions.push_back({x, 0, 0});
    m.restPositions.push_back({x, 1, 0.1f * i});
    x += 0.3f * (i + 1);
  }
  for (int i = 0; i < quads; ++i) {
    m.faceVertexCounts.push_back(4);
    for (int v : {2 * i, 2 * i + 2, 2 * i + 3, 2 * i + 1}) m.faceVertexIndices.push_back(v);
  }
  m.finalize();
  return m;
}

// The undisplaced point (u, v) of a one-quad mesh's bilinear patch, in object space.
Vec3f bilerpCorner(const Mesh& m, float u, float v) {
  const auto& p = m.restPositions;
  return (p[0] * (1 - u) + p[1] * u) * (1 - v) + (p[3] * (1 - u) + p[2] * u) * v;
}

struct Tessellated {
  GridStore store;
  std::vector<PatchRates> rates;
};

Tessellated tessellateAll(const Mesh& mesh, const Transform& world, const EdgeTarget& target) {
  Tessellated out;
  Material material;
  for (const QuadPatch& q : mesh.patches) {
    PlanarPatch patch = PlanarPatch::fromMesh(mesh, q, world, material);
    PatchRates rates = planarRates(patch, target);
    out.rates.push_back(rates);
    for (int g = 0; g < rates.gridCount(); ++g) {
      SubPatch sub = subPatchOfGrid(rates, g);
      Grid grid;
      grid.nu = uint16_t(sub.cellsU);
      grid.nv = uint16_t(sub.cellsV);
      grid.firstVertex = uint32_t(out.store.positions.size());
      grid.firstNode = uint32_t(out.store.bvh.size());
      out.store.grids.push_back(grid);
      out.store.positions.resize(out.store.positions.size() + grid.vertexCount());
      out.store.normals.resize(out.store.positions.size());
      out.store.uvs.resize(out.store.positions.size());
      out.store.bvh.resize(out.store.bvh.size() + GridStore::bvhNodeCount(grid.nu, grid.nv));
      tessellatePlanarGrid(patch, rates, sub, &out.store, uint32_t(out.store.grids.size() - 1));
    }
  }
  return out;
}

// Every distinct boundary segment of every grid, keyed by its end points' bits: in a watertight
// tessellation each interior segment is used by exactly two grid cells' sides.
struct Key {
  float x0, y0, z0, x1, y1, z1;
  bool operator<(const Key& o) const {
    return std::tie(x0, y0, z0, x1, y1, z1) < std::tie(o.x0, o.y0, o.z0, o.x1, o.y1, o.z1);
  }
};

}  // namespace

// A displaced patch's bounds hold every displaced vertex under a shear: x' = x + y + z moves
// the unit normal (1,1,1)/sqrt(3) by sqrt(3) along x, past the largest column length (sqrt(2))
// that padded the bounds before (issue 14's transform audit).
TEST(PlanarPatch, DisplacedBoundsHoldEveryVertexUnderAShear) {
  const Vec3f n = normalize(Vec3f(1, 1, 1));
  Vec3f s, t;
  coordinateSystem(n, &s, &t);
  Mesh mesh;
  mesh.name = "tilted";
  mesh.restPositions = {s * -1.f + t * -1.f, s - t, s + t, t - s};
  mesh.faceVertexCounts = {4};
  mesh.faceVertexIndices = {0, 1, 2, 3};
  mesh.finalize();
  Material material;
  material.displacement = {Displacement::Kind::Texture, 0.5f, 4, ""};  // a checker: height 0 or 0.5
  Transform shear;
  shear.m[0][1] = shear.m[0][2] = 1;
  const PlanarPatch patch = PlanarPatch::fromMesh(mesh, mesh.patches[0], shear, material);
  const Bounds3f bounds = patch.worldBounds();
  PatchRates rates;
  rates.nu = rates.nv = 16;
  for (int& e : rates.edge) e = 16;
  float reach = 0;
  for (int j = 0; j <= 16; ++j)
    for (int i = 0; i <= 16; ++i) {
      Vec3f p, normal;
      Vec2f uv;
      planarVertex(patch, rates, i, j, &p, &normal, &uv);
      EXPECT_TRUE(bounds.contains(p)) << i << "," << j;
      reach = std::max(reach, std::abs(p.x - shear.point(bilerpCorner(mesh, i / 16.f, j / 16.f)).x));
    }
  EXPECT_GT(reach, 0.5f * std::sqrt(2.f));  // the shear reaches past the old pad
}

TEST(PlanarTessellation, EdgeRatesArePowersOfTwoThatMeetTheTarget) {
  for (float len : {0.01f, 0.9f, 1.f, 1.1f, 3.f, 17.f, 1000.f}) {
    const int r = edgeRate({0, 0, 0}, {len, 0, 0}, 1.f);
    EXPECT_EQ(r & (r - 1), 0) << len;
    EXPECT_LE(len / r, 1.f + 1e-6f) << len;
    if (r > 1) {
      EXPECT_GT(len / (r / 2), 1.f) << len;  // not finer than needed
    }
  }
  EXPECT_EQ(edgeRate({0, 0, 0}, {1e9f, 0, 0}, 1.f), kMaxEdgeRate);
  EXPECT_EQ(edgeRate({0, 0, 0}, {1, 0, 0}, 0.f), 1);  // no target: no tessellation
}

TEST(PlanarTessellation, MicropolygonEdgesMeetTheTarget) {
  Mesh mesh = stripMesh(6);
  const float target = 0.07f;
  Tessellated t = tessellateAll(mesh, Transform(), [&](const Bounds3f&) { return target; });
  for (const Grid& g : t.store.grids) {
    const Vec3f* p = &t.store.positions[g.firstVertex];
    for (int j = 0; j <= g.nv; ++j)
      for (int i = 0; i < g.nu; ++i) {
        const float len = distance(p[j * (g.nu + 1) + i], p[j * (g.nu + 1) + i + 1]);
        EXPECT_LE(len, target * 1.0001f);
      }
  }
  EXPECT_GT(t.store.grids.size(), mesh.patches.size());  // big patches were split into grids
}

TEST(PlanarTessellation, NeighboursAtDifferentRatesShareEveryBoundaryVertex) {
  Mesh mesh = stripMesh(5);
  // A target that changes along x makes neighbouring patches choose different interior rates.
  const Transform world = Transform::translate({1.5e5f, 0, -2e4f}) * Transform::rotate(17, {1, 2, 3});
  const Vec3f start = world.point({0, 0, 0});
  EdgeTarget target = [&](const Bounds3f& b) { return 0.02f + 0.05f * distance(b.center(), start); };
  Tessellated t = tessellateAll(mesh, world, target);
  bool ratesDiffer = false;
  for (size_t i = 1; i < t.rates.size(); ++i) ratesDiffer |= t.rates[i].nv != t.rates[i - 1].nv;
  ASSERT_TRUE(ratesDiffer);
  // Count the directed cell sides along each grid border; in a crack-free tessellation every
  // segment (with collapsed ones ignored) inside the surface appears exactly twice.
  std::map<Key, int> segments;
  for (const Grid& g : t.store.grids) {
    const Vec3f* p = &t.store.positions[g.firstVertex];
    const int row = g.nu + 1;
    auto add = [&](Vec3f a, Vec3f b) {
      if (a == b) return;
      if (std::tie(b.x, b.y, b.z) < std::tie(a.x, a.y, a.z)) std::swap(a, b);
      segments[{a.x, a.y, a.z, b.x, b.y, b.z}]++;
    };
    for (int i = 0; i < g.nu; ++i) {
      add(p[i], p[i + 1]);
      add(p[g.nv * row + i], p[g.nv * row + i + 1]);
    }
    for (int j = 0; j < g.nv; ++j) {
      add(p[j * row], p[(j + 1) * row]);
      add(p[j * row + g.nu], p[(j + 1) * row + g.nu]);
    }
  }
  // Border segments of the whole strip appear once; all others twice. Count the once-only ones
  // that are not on the strip's outer border (y = 0 or y = 1 rows and the two end columns).
  int open = 0, shared = 0;
  for (auto& [key, count] : segments) {
    if (count == 2) ++shared;
    if (count > 2) ++open;  // a segment used thrice would be overlapping geometry
  }
  EXPECT_EQ(open, 0);
  EXPECT_GT(shared, 0);
  // The outer border of the strip: 2 rows of segments (along x) + 2 end columns.
  int border = 0;
  for (auto& [key, count] : segments) border += count == 1;
  int expectedBorder = 0;
  for (size_t q = 0; q < t.rates.size(); ++q) {
    expectedBorder += t.rates[q].edge[0] + t.rates[q].edge[2];
    if (q == 0) expectedBorder += t.rates[q].edge[3];
    if (q + 1 == t.rates.size()) expectedBorder += t.rates[q].edge[1];
  }
  EXPECT_EQ(border, expectedBorder);
}

TEST(PlanarTessellation, TrianglesBecomeDegenerateQuadsAndTessellate) {
  Mesh m;
  m.name = "tri";
  m.restPositions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  m.faceVertexCounts = {3};
  m.faceVertexIndices = {0, 1, 2};
  m.finalize();
  ASSERT_EQ(m.patches.size(), 1u);
  EXPECT_EQ(m.patches[0].v[2], m.patches[0].v[3]);
  Tessellated t = tessellateAll(m, Transform(), [](const Bounds3f&) { return 0.1f; });
  // Every vertex lies inside the triangle (x, y >= 0, x + y <= 1).
  for (Vec3f p : t.store.positions) {
    EXPECT_GE(p.x, -1e-6f);
    EXPECT_GE(p.y, -1e-6f);
    EXPECT_LE(p.x + p.y, 1 + 1e-5f);
  }
}

TEST(PlanarTessellation, DisplacementKeepsSharedVerticesShared) {
  Mesh mesh = stripMesh(4);
  Material bumpy;
  bumpy.displacement = {Displacement::Kind::Noise, 0.05f, 3.f, ""};
  const Transform identity;
  EdgeTarget target = [](const Bounds3f& b) { return 0.02f + 0.04f * b.center().x; };
  // The distinct vertices on patch k's right edge must be, bit for bit, those on patch k+1's
  // left edge, although the two patches tessellate that edge at different interior rates.
  using PointSet = std::set<std::tuple<float, float, float>>;
  std::vector<PointSet> left, right;
  bool ratesDiffer = false;
  int previousNv = -1;
  for (const QuadPatch& q : mesh.patches) {
    PlanarPatch patch = PlanarPatch::fromMesh(mesh, q, identity, bumpy);
    ASSERT_NE(patch.displacement, nullptr);
    PatchRates rates = planarRates(patch, target);
    ratesDiffer |= previousNv >= 0 && previousNv != rates.nv;
    previousNv = rates.nv;
    PointSet l, r;
    for (int j = 0; j <= rates.nv; ++j) {
      Vec3f p, n;
      Vec2f uv;
      planarVertex(patch, rates, 0, j, &p, &n, &uv);
      l.insert({p.x, p.y, p.z});
      planarVertex(patch, rates, rates.nu, j, &p, &n, &uv);
      r.insert({p.x, p.y, p.z});
    }
    left.push_back(l);
    right.push_back(r);
  }
  EXPECT_TRUE(ratesDiffer);
  for (size_t k = 0; k + 1 < left.size(); ++k) EXPECT_EQ(right[k], left[k + 1]) << "between patches " << k << " and " << k + 1;
}

// The Embree tracer sizes its memory from gridLayoutSize before layoutGrids allocates: both must
// count the same grids, vertices, cells and BVH nodes, at every rate up to several grids a patch.
TEST(PlanarTessellation, LayoutSizeCountsWhatTheLayoutMakes) {
  std::vector<PatchRates> rates;
  for (int nu : {1, 2, 8, kMaxGridCells, 4 * kMaxGridCells})
    for (int nv : {1, 4, 2 * kMaxGridCells}) {
      PatchRates r;
      r.edge = {nu, nv, nu, nv};
      r.nu = nu, r.nv = nv;
      rates.push_back(r);
    }
  const GridLayoutSize size = gridLayoutSize(rates);
  for (bool bvhs : {true, false}) {
    GridStore store;
    const std::vector<uint32_t> first = layoutGrids(rates, &store, bvhs);
    EXPECT_EQ(size.grids, store.grids.size());
    EXPECT_EQ(first.back(), store.grids.size());
    EXPECT_EQ(size.vertices, store.positions.size());
    EXPECT_EQ(size.cells, store.micropolygonCount());
    EXPECT_EQ(bvhs ? size.bvhNodes : 0u, store.bvh.size());
  }
}

}  // namespace razor
