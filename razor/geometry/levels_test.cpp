#include "razor/geometry/levels.h"
#include "razor/geometry/lod.h"

#include <gtest/gtest.h>

#include <bit>
#include <cstring>
#include <map>
#include <random>
#include <set>
#include <tuple>

namespace razor {

namespace {

// A 5 x 3 sheet of non-planar bilinear quads (every vertex lifted a little at random) whose
// columns widen along x and rows fan out, so neighbouring patches choose different rates at one
// threshold and opposite edges of a patch differ (the shorter one's vertices snap).
Mesh wavySheet(uint64_t seed) {
  Mesh m;
  m.name = "sheet";
  std::mt19937_64 rng(seed);
  auto jitter = [&] { return float(rng() % 1000) / 1000.f - 0.5f; };
  const int nx = 5, ny = 3;
  float x = 0;
  for (int i = 0; i <= nx; ++i) {
    for (int j = 0; j <= ny; ++j) m.restPositions.push_back({x, float(j) * (0.3f + 0.08f * float(i * i)), 0.3f * jitter()});
    x += 0.35f * (i + 1);
  }
  for (int i = 0; i < nx; ++i)
    for (int j = 0; j < ny; ++j) {
      const int a = i * (ny + 1) + j;
      m.faceVertexCounts.push_back(4);
      for (int v : {a, a + ny + 1, a + ny + 2, a + 1}) m.faceVertexIndices.push_back(v);
    }
  return m;
}

Scene sheetScene(bool displaced, bool far = true) {
  Scene scene;
  Material material;
  if (displaced) {
    material.displacement.kind = Displacement::Kind::Waves;
    material.displacement.amplitude = 0.05f;
    material.displacement.frequency = 1.3f;
  }
  const int mat = scene.addMaterial(material);
  Mesh mesh = wavySheet(7);
  mesh.material = mat;
  const Transform place = far ? Transform::translate({148376, 1234, -223423}) * Transform::rotate(23, {1, 2, 3})
                              : Transform::rotate(23, {1, 2, 3});
  scene.addNode(Scene::kRoot, "sheet", place, scene.addMesh(mesh));
  scene.updateWorld();
  return scene;
}

struct Bits {
  uint32_t x, y, z;
  auto operator<=>(const Bits&) const = default;
};
Bits bitsOf(Vec3f v) {
  Bits b;
  std::memcpy(&b.x, &v.x, 4);
  std::memcpy(&b.y, &v.y, 4);
  std::memcpy(&b.z, &v.z, 4);
  return b;
}

// Distance from p to triangle (a, b, c) (Ericson, Real-Time Collision Detection 5.1.5), in
// double.
double pointTriangleDistance(Vec3f pf, Vec3f af, Vec3f bf, Vec3f cf) {
  struct D { double x, y, z; };
  auto sub = [](D u, D v) { return D{u.x - v.x, u.y - v.y, u.z - v.z}; };
  auto dotd = [](D u, D v) { return u.x * v.x + u.y * v.y + u.z * v.z; };
  auto add = [](D u, D v, double s) { return D{u.x + v.x * s, u.y + v.y * s, u.z + v.z * s}; };
  const D p{pf.x, pf.y, pf.z}, a{af.x, af.y, af.z}, b{bf.x, bf.y, bf.z}, c{cf.x, cf.y, cf.z};
  auto dist = [&](D q) { D d = sub(p, q); return std::sqrt(dotd(d, d)); };
  const D ab = sub(b, a), ac = sub(c, a), ap = sub(p, a);
  const double d1 = dotd(ab, ap), d2 = dotd(ac, ap);
  if (d1 <= 0 && d2 <= 0) return dist(a);
  const D bp = sub(p, b);
  const double d3 = dotd(ab, bp), d4 = dotd(ac, bp);
  if (d3 >= 0 && d4 <= d3) return dist(b);
  const double vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return dist(add(a, ab, d1 / (d1 - d3)));
  const D cp = sub(p, c);
  const double d5 = dotd(ab, cp), d6 = dotd(ac, cp);
  if (d6 >= 0 && d5 <= d6) return dist(c);
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return dist(add(a, ac, d2 / (d2 - d6)));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) {
    const D bc = sub(c, b);
    return dist(add(b, bc, (d4 - d3) / ((d4 - d3) + (d5 - d6))));
  }
  const double denom = 1 / (va + vb + vc);
  return dist(add(add(a, ab, vb * denom), ac, vc * denom));
}

}  // namespace

TEST(Levels, RatesNestAndEveryVertexSurvivesIntoTheFinerLevel) {
  for (bool displaced : {false, true}) {
    Scene scene = sheetScene(displaced);
    ScenePatchSource source(scene, true);
    LevelSet levels{4.f, 9};
    LatticeArena arena;
    int doubled = 0, kept = 0, snapped = 0;
    for (size_t p = 0; p < source.size(); ++p)
      source.visit(p, [&](const LevelPatch& patch) {
        for (int l = 0; l + 1 < levels.count; ++l) {
          const LevelLattice* coarse = makeLevelLattice(patch, levels, l, &arena);
          const LevelLattice* fine = makeLevelLattice(patch, levels, l + 1, &arena);
          const PatchRates &c = coarse->rates, &f = fine->rates;
          for (int e = 0; e < 4; ++e) {
            EXPECT_TRUE(f.edge[e] == c.edge[e] || f.edge[e] == 2 * c.edge[e]) << e;
            (f.edge[e] == c.edge[e] ? kept : doubled)++;
          }
          EXPECT_TRUE(f.nu == c.nu || f.nu == 2 * c.nu);
          EXPECT_TRUE(f.nv == c.nv || f.nv == 2 * c.nv);
          // Every coarse vertex, snapped boundary vertices included, is a fine vertex bit for bit.
          std::set<Bits> fineBits;
          for (size_t v = 0; v < fine->vertexCount(); ++v) fineBits.insert(bitsOf(fine->position[v]));
          for (int j = 0; j <= c.nv; ++j)
            for (int i = 0; i <= c.nu; ++i) {
              const Vec3f q = coarse->position[j * coarse->row() + i];
              EXPECT_TRUE(fineBits.count(bitsOf(q))) << "level " << l << " vertex " << i << "," << j;
              int k;
              const int e = boundaryEdge(c, i, j, &k);
              if (e >= 0 && c.edge[e] < ((e == 0 || e == 2) ? c.nu : c.nv)) ++snapped;
              // Interior vertices keep their lattice place too.
              if (e < 0) {
                const int fi = i * (f.nu / c.nu), fj = j * (f.nv / c.nv);
                EXPECT_EQ(bitsOf(fine->position[fj * fine->row() + fi]), bitsOf(q));
              }
            }
        }
      });
    EXPECT_GT(doubled, 0);
    EXPECT_GT(kept, 0);
    EXPECT_GT(snapped, 0);  // the test met snapped boundary vertices
  }
}

TEST(Levels, CorrespondingPointsLieOnTheCoarseSurface) {
  Scene scene = sheetScene(true, false);
  ScenePatchSource source(scene, true);
  LevelSet levels{4.f, 8};
  LatticeArena arena;
  double worst = 0;
  size_t checked = 0, moved = 0;
  for (size_t p = 0; p < source.size(); ++p)
    source.visit(p, [&](const LevelPatch& patch) {
      for (int l = 1; l < levels.count; ++l) {
        const LevelLattice* coarse = makeLevelLattice(patch, levels, l - 1, &arena);
        const LevelLattice* fine = makeLevelLattice(patch, levels, l, &arena);
        if (fine->rates == coarse->rates) continue;
        const int crow = coarse->row();
        for (size_t v = 0; v < fine->vertexCount(); ++v) {
          const Vec3f q = fine->coarsePosition[v];
          double best = 1e30;
          // The coarse cells around the vertex's parameters.
          const int fi = int(v % fine->row()), fj = int(v / fine->row());
          const int ci = fi * coarse->rates.nu / fine->rates.nu, cj = fj * coarse->rates.nv / fine->rates.nv;
          for (int j = std::max(cj - 1, 0); j < std::min(cj + 2, coarse->rates.nv); ++j)
            for (int i = std::max(ci - 1, 0); i < std::min(ci + 2, coarse->rates.nu); ++i) {
              const Vec3f* P = coarse->position;
              const int v00 = j * crow + i;
              best = std::min({best, pointTriangleDistance(q, P[v00], P[v00 + 1], P[v00 + crow + 1]),
                               pointTriangleDistance(q, P[v00], P[v00 + crow + 1], P[v00 + crow])});
            }
          worst = std::max(worst, best);
          ++checked;
          moved += !(q == fine->position[v]);
        }
      }
    });
  EXPECT_GT(checked, 1000u);
  EXPECT_GT(moved, 100u);  // the levels differ: the sheet is curved and displaced
  EXPECT_LT(worst, 1e-5) << "of " << checked;  // patches about 1 m across
}

namespace {

// Flat polygons whose patches snap hard: n-gons fanned into thin triangles (degenerate quads,
// one collapsed edge), wound both ways, and a trapezoid whose top is 1/24 of its base; rotated.
Scene flatPolygonsScene() {
  Scene scene;
  const int mat = scene.addMaterial(Material{});
  Mesh m;
  m.name = "flat";
  auto addFace = [&](const std::vector<Vec3f>& corners) {
    m.faceVertexCounts.push_back(int(corners.size()));
    for (Vec3f p : corners) {
      m.faceVertexIndices.push_back(int(m.restPositions.size()));
      m.restPositions.push_back(p);
    }
  };
  float x = 0;
  for (int sides : {7, 24})
    for (bool reversed : {false, true}) {
      std::vector<Vec3f> corners;
      for (int k = 0; k < sides; ++k) {
        const double a = 2 * M_PI * (reversed ? sides - 1 - k : k) / sides;
        corners.push_back({x + float(std::cos(a)), float(std::sin(a)), 0});
      }
      addFace(corners);
      x += 2.5f;
    }
  addFace({{x, -1, 0}, {x + 3, -1, 0}, {x + 1.5625f, 0.7f, 0}, {x + 1.4375f, 0.7f, 0}});
  m.material = mat;
  scene.addNode(Scene::kRoot, "flat", Transform::rotate(23, {1, 2, 3}), scene.addMesh(m));
  scene.updateWorld();
  return scene;
}

}  // namespace

TEST(Levels, BlendsOfFlatPatchesNeverFold) {
  // On a flat patch every level lies in one plane, so a blend of two levels can only go wrong
  // in that plane: by folding, a triangle turning over onto its neighbours (double hits). Each
  // micro-triangle, at every blend weight, must keep the face's orientation.
  Scene scene = flatPolygonsScene();
  ScenePatchSource source(scene, false);
  LevelSet levels{2.f, 8};
  LatticeArena arena;
  size_t triangles = 0, snappedPairs = 0;
  double worst = 0;
  for (size_t p = 0; p < source.size(); ++p)
    source.visit(p, [&](const LevelPatch& patch) {
      Vec3f normal(0.f);  // the face's, from the first lattice
      for (int l = 1; l < levels.count; ++l) {
        const LevelLattice* L = makeLevelLattice(patch, levels, l, &arena);
        const PatchRates& c = L->coarseRates;
        snappedPairs += c.edge[1] < c.nv || c.edge[3] < c.nv || c.edge[0] < c.nu || c.edge[2] < c.nu;
        if (normal == Vec3f(0.f)) {
          normal = normalize(cross(L->position[L->rates.nu] - L->position[0],
                                   L->position[L->vertexCount() - 1] - L->position[0]));
        }
        const int row = L->row();
        for (int j = 0; j < L->rates.nv; ++j)
          for (int i = 0; i < L->rates.nu; ++i) {
            const int v00 = j * row + i;
            const int tri[2][3] = {{v00, v00 + 1, v00 + row + 1}, {v00, v00 + row + 1, v00 + row}};
            for (const auto& t : tri)
              for (int step = 0; step <= 8; ++step) {
                const float w = float(step) / 8;
                Vec3f q[3];
                for (int k = 0; k < 3; ++k)
                  q[k] = L->position[t[k]] + (L->coarsePosition[t[k]] - L->position[t[k]]) * w;
                // Relative to its edges: a fold turns the sine negative (the old
                // correspondence reached -2.6e-4 here), rounding of a collapsed triangle leaves
                // it near 0.
                const Vec3f e1 = q[1] - q[0], e2 = q[2] - q[0];
                const double scale = double(length(e1)) * length(e2);
                if (scale > 0) worst = std::min(worst, dot(cross(e1, e2), normal) / scale);
                ++triangles;
              }
          }
      }
    });
  EXPECT_GT(snappedPairs, 4u);   // the level pairs met snapped coarse borders
  EXPECT_GT(triangles, 10000u);
  EXPECT_GT(worst, -1e-5) << "a blended micro-triangle turned over (sine of its angle: " << worst << ")";
}

TEST(Levels, NeighboursShareBoundaryCorrespondenceBitForBit) {
  for (bool displaced : {false, true}) {
    Scene scene = sheetScene(displaced);
    ScenePatchSource source(scene, true);
    LevelSet levels{4.f, 9};
    LatticeArena arena;
    for (int l = 1; l < levels.count; ++l) {
      // Boundary vertex bits -> corresponding point bits, from every patch that has the vertex.
      std::map<Bits, std::set<Bits>> seen;
      std::map<Bits, int> patchesWith;
      for (size_t p = 0; p < source.size(); ++p)
        source.visit(p, [&](const LevelPatch& patch) {
          const LevelLattice* L = makeLevelLattice(patch, levels, l, &arena);
          std::set<Bits> mine;
          for (int j = 0; j <= L->rates.nv; ++j)
            for (int i = 0; i <= L->rates.nu; ++i) {
              int k;
              if (boundaryEdge(L->rates, i, j, &k) < 0) continue;
              const int v = j * L->row() + i;
              seen[bitsOf(L->position[v])].insert(bitsOf(L->coarsePosition[v]));
              mine.insert(bitsOf(L->position[v]));
            }
          for (const Bits& b : mine) patchesWith[b]++;
        });
      int shared = 0;
      for (auto& [vertex, corresponding] : seen) {
        EXPECT_EQ(corresponding.size(), 1u) << "level " << l;
        shared += patchesWith[vertex] > 1;
      }
      EXPECT_GT(shared, 10) << "level " << l;
    }
  }
}

TEST(Levels, LatticeBoxesHoldEveryBlend) {
  Scene scene = sheetScene(true);
  ScenePatchSource source(scene, true);
  LevelSet levels{4.f, 7};
  LatticeArena arena;
  source.visit(3, [&](const LevelPatch& patch) {
    const LevelLattice* L = makeLevelLattice(patch, levels, 6, &arena);
    const int row = L->row();
    for (int j = 0; j < L->rates.nv; ++j)
      for (int i = 0; i < L->rates.nu; ++i) {
        // The leaf that holds cell (i, j) must hold both ends of each vertex's blend segment.
        int node = 0;
        while (L->nodes[node].right >= 0) {
          const LatticeNode& left = L->nodes[node + 1];
          node = (i >= left.u0 && i < left.u1 && j >= left.v0 && j < left.v1) ? node + 1 : L->nodes[node].right;
        }
        for (int v : {j * row + i, j * row + i + 1, (j + 1) * row + i, (j + 1) * row + i + 1})
          for (float w : {0.f, 0.3f, 1.f}) {
            const Vec3f b = L->coarsePosition[v] + (L->position[v] - L->coarsePosition[v]) * w;
            EXPECT_TRUE(L->nodes[node].box.contains(b));
          }
      }
    EXPECT_EQ(L->nodes[0].u1, L->rates.nu);
    EXPECT_GE(L->rates.nu, 16);
  });
}

// A Catmull-Clark mesh instanced twice (a rotation with shear and a mirror, far from the origin):
// the rates the scene's source gives each patch at every level (from the curve lengths it keeps
// per instance, made once) are the rates measured afresh, curve by curve, under that instance's
// transform, whichever instance asks first and however often.
TEST(Levels, CatmullClarkRatesFromKeptCurveLengthsAreTheMeasuredRates) {
  Mesh cage;
  cage.name = "cage";
  cage.scheme = SubdivisionScheme::CatmullClark;
  for (int i = 0; i < 8; ++i) cage.restPositions.push_back({i & 1 ? 1.f : -1.f, i & 2 ? 0.4f : -0.4f, i & 4 ? 2.f : -2.f});
  for (const auto& f : std::vector<std::array<int, 4>>{{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}}) {
    cage.faceVertexCounts.push_back(4);
    for (int v : f) cage.faceVertexIndices.push_back(v);
  }
  cage.finalize();
  Scene scene;
  scene.addMaterial(Material{});
  const int mesh = scene.addMesh(cage);
  Transform shear;
  shear.m[0][1] = 0.7f;
  const int nodes[2] = {
      scene.addNode(Scene::kRoot, "sheared", Transform::rotate(37, {1, 2, 3}) * shear, mesh),
      scene.addNode(Scene::kRoot, "mirrored", Transform::translate({1.5e5f, -3, 7}) * Transform::scale({-3, 1, 0.25f}), mesh)};
  scene.updateWorld();
  const CatmullClarkMesh cc(scene.meshes[mesh]);
  const ScenePatchSource source(scene, false, {&cc});  // world frames: the transforms themselves
  ASSERT_EQ(source.size(), size_t(2 * cc.patchCount()));
  const float thresholds[] = {3.f, 0.5f, 0.07f, 0.011f, 0.0013f};
  int differ = 0;
  for (int pass = 0; pass < 2; ++pass)
    for (size_t p = 0; p < source.size(); ++p) {
      const size_t node = p < size_t(cc.patchCount()) ? 0 : 1, patch = p % size_t(cc.patchCount());
      const Transform& toFrame = scene.nodes[nodes[node]].world;
      source.visit(p, [&](const LevelPatch& lp) {
        for (float t : thresholds) {
          const PatchRates kept = lp.rates(t);
          const PatchRates measured =
              catmullClarkRates(cc, int(patch), toFrame, [t](const Bounds3f&) { return t; });
          for (int e = 0; e < 4; ++e) EXPECT_EQ(kept.edge[e], measured.edge[e]) << "patch " << p << " edge " << e << " at " << t;
          EXPECT_EQ(kept.nu, measured.nu);
          EXPECT_EQ(kept.nv, measured.nv);
          if (pass == 0 && node == 1) {
            const PatchRates other = catmullClarkRates(cc, int(patch), scene.nodes[nodes[0]].world, [t](const Bounds3f&) { return t; });
            differ += !(other == kept);
          }
        }
      });
    }
  EXPECT_GT(differ, 0);  // the instances' rates differ: a length kept for the wrong one would show
}


// RayLodLanes::set from directions and differentials (the packets' setup, all lanes at once)
// gives every lane the bits of the scalar RayLod: camera-like and secondary differentials,
// unnormalised directions.
TEST(RayLodLanes, LaneWiseSetupIsTheScalarOne) {
  constexpr int W = 8;
  using F = Lanes<W>::F;
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1, 1);
  LevelScales scales;
  scales.count = 9;
  scales.logE0m = 3.5f;
  for (int round = 0; round < 300; ++round) {
    const int count = 1 + round % W;
    Ray rays[W];
    RayDifferential diffs[W];
    const RayDifferential* diff[W];
    F d[3]{};
    for (int k = 0; k < count; ++k) {
      rays[k].origin = Vec3f(u(rng), u(rng), u(rng)) * 10.f;
      rays[k].direction = Vec3f(u(rng), u(rng), u(rng)) * (1 + 9 * (u(rng) + 1));
      RayDifferential& df = diffs[k];
      if (round % 2) df.dOriginX = Vec3f(u(rng), u(rng), u(rng)) * 1e-3f, df.dOriginY = Vec3f(u(rng), u(rng), u(rng)) * 1e-3f;
      df.dDirectionX = Vec3f(u(rng), u(rng), u(rng)) * 1e-2f;
      df.dDirectionY = Vec3f(u(rng), u(rng), u(rng)) * 1e-2f;
      df.originScale = round % 3 ? 0.f : 1e-3f * (u(rng) + 1);
      diff[k] = &df;
      for (int a = 0; a < 3; ++a) d[a][k] = rays[k].direction[a];
    }
    RayLodLanes<W> atOnce;
    atOnce.set(d, diff, count);
    auto same = [](float a, float b) { return std::bit_cast<uint32_t>(a) == std::bit_cast<uint32_t>(b); };
    for (int k = 0; k < count; ++k) {
      const RayLod scalar(rays[k], diffs[k], scales);
      const RayLod lane = atOnce.lane(k, rays[k].origin, rays[k].direction, diffs[k].originScale, scales);
      for (int a = 0; a < 3; ++a) {
        ASSERT_TRUE(same(lane.ax[a], scalar.ax[a]) && same(lane.bx[a], scalar.bx[a]) && same(lane.ay[a], scalar.ay[a]) &&
                    same(lane.by[a], scalar.by[a]))
            << "round " << round << " lane " << k << " axis " << a;
      }
      ASSERT_TRUE(same(lane.invDirectionLength2, scalar.invDirectionLength2));
      ASSERT_TRUE(same(lane.originScale2, scalar.originScale2) && same(lane.originScale, scalar.originScale));
      ASSERT_EQ(lane.pinhole, scalar.pinhole);
      ASSERT_TRUE(same(lane.logE0m, scalar.logE0m) && same(lane.maxLevel, scalar.maxLevel));
    }
  }
}

}  // namespace razor
