// The multiresolution engine's traversal counters (MultiresSettings::countTraversal,
// core/traversal_counts.h): counts that can be predicted, single rays against packets, the ray
// type labels, and that counting changes no hit. The engines here count through their settings,
// so these run in every build.
#include "razor/core/traversal_counts.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "razor/accel/engine_stats.h"
#include "razor/accel/multires_engine.h"
#include "razor/intersect/box.h"
#include "razor/scene/scene.h"

namespace razor {

namespace {

Scene sceneOf(Mesh mesh, Displacement displacement = {}) {
  Scene scene;
  Material material;
  material.displacement = displacement;
  mesh.material = scene.addMaterial(material);
  scene.addNode(Scene::kRoot, mesh.name, Transform(), scene.addMesh(std::move(mesh)));
  scene.updateWorld();
  return scene;
}

// The planar unit quad [0, 1]^2 at z = 0.
Scene unitQuad() {
  Mesh quad;
  quad.name = "quad";
  quad.restPositions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
  quad.faceVertexCounts = {4};
  quad.faceVertexIndices = {0, 1, 2, 3};
  return sceneOf(quad);
}

// A bumpy height field of n x n non-planar quads over [0, 1]^2, displaced by waves: patches that
// blend level pairs along rays whose scale crosses levels.
Scene bumpyField(int n) {
  Mesh field;
  field.name = "field";
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i)
      field.restPositions.push_back(
          {float(i) / n, float(j) / n, 0.08f * std::sin(float(3 * i + 2 * j)) * float((i + j) % 2)});
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int v = j * (n + 1) + i;
      field.faceVertexCounts.push_back(4);
      field.faceVertexIndices.insert(field.faceVertexIndices.end(), {v, v + 1, v + n + 2, v + n + 1});
    }
  Displacement waves;
  waves.kind = Displacement::Kind::Waves;
  waves.amplitude = 0.02f;
  waves.frequency = 4;
  return sceneOf(field, waves);
}

MultiresSettings counting(MultiresSettings settings = {}) {
  settings.countTraversal = true;
  return settings;
}

// The engine's counts so far in one bucket (a RayType, or kUnlabelledRays), read into `keep`.
const TraversalCounts& countsOf(const MultiresEngine& engine, size_t bucket, MultiresStats* keep) {
  *keep = engine.stats();
  return keep->traversal[bucket];
}

void expectNoWork(const TraversalCounts& c, const std::string& what) {
  for (const TraversalStep& s : kTraversalSteps) {
    EXPECT_EQ((c.*s.count).steps, 0u) << what << " " << s.name;
    EXPECT_EQ((c.*s.count).lanes, 0u) << what << " " << s.name;
  }
}

// Camera-like 4 x 4 bundles from above the field toward random points on it, pixel sizes
// spanning several levels (so their segments blend level pairs).
struct Bundles {
  std::vector<Ray> rays;
  std::vector<RayDifferential> diffs;
};

Bundles bundlesOverTheField(int count) {
  Bundles b;
  std::mt19937_64 rng(7);
  auto uniform = [&] { return float(rng() >> 11) * 0x1.0p-53f; };
  for (int bundle = 0; bundle < count; ++bundle) {
    const Vec3f eye(uniform() * 2 - 0.5f, uniform() * 2 - 0.5f, 1.5f + uniform());
    const Vec3f at(0.1f + 0.8f * uniform(), 0.1f + 0.8f * uniform(), 0);
    Vec3f e1, e2;
    coordinateSystem(normalize(at - eye), &e1, &e2);
    const float pixel = 0.002f * std::exp2(float(bundle % 5));
    for (int y = 0; y < 4; ++y)
      for (int x = 0; x < 4; ++x) {
        b.rays.push_back({eye, normalize(at - eye) + (e1 * float(x) + e2 * float(y)) * pixel});
        RayDifferential d;
        d.dDirectionX = e1 * pixel;
        d.dDirectionY = e2 * pixel;
        b.diffs.push_back(d);
      }
  }
  return b;
}

}  // namespace

TEST(TraversalCounts, ARayThatMissesTheSceneBoxVisitsNothing) {
  const Scene scene = unitQuad();
  for (int width : {1, 8}) {
    MultiresSettings settings = counting();
    settings.packetWidth = width;
    MultiresEngine engine;
    engine.build(scene, settings);
    const Ray away[3] = {{{5, 5, 5}, {1, 0, 0}}, {{-2, 0.5f, 0.5f}, {-1, 0, 0}}, {{0.5f, 0.5f, 3}, {0, 0, 1}}};
    const RayDifferential diffs[3]{};
    {
      const RayTypeLabel label(RayType::PointShadow);
      bool blocked[3];
      engine.occludedPacket(away, diffs, 3, blocked);
      for (bool b : blocked) EXPECT_FALSE(b);
    }
    MultiresStats st;
    const TraversalCounts& c = countsOf(engine, size_t(RayType::PointShadow), &st);
    const std::string what = "width " + std::to_string(width);
    EXPECT_TRUE(st.traversalCounted);
    EXPECT_EQ(c.rays, 3u) << what;
    EXPECT_EQ(c.packets, width == 1 ? 0u : 1u) << what;
    expectNoWork(c, what);
    for (size_t type = 0; type < st.traversal.size(); ++type) {
      if (type == size_t(RayType::PointShadow)) continue;
      EXPECT_EQ(st.traversal[type].rays, 0u) << tracedRayTypeName(type);
    }
  }
}

TEST(TraversalCounts, ARayOntoOneQuadAtLevelZeroTestsItsOneCell) {
  MultiresSettings settings = counting();
  settings.fixedLevel = 0;
  settings.gridCells = 0;  // the patch's whole lattice below the base leaf: no grids
  MultiresEngine engine;
  const Scene scene = unitQuad();  // the engine reads it until the frame ends
  engine.build(scene, settings);
  ASSERT_EQ(engine.patchCount(), 1u);
  const Ray down{{0.3f, 0.6f, 2}, {0, 0, -1}};
  SurfaceHit hit;
  ASSERT_TRUE(engine.intersect(down, RayDifferential{}, &hit));
  const LevelLattice& lattice = engine.lattice(0, 0);
  ASSERT_EQ(lattice.cellCount(), 1u);
  ASSERT_EQ(lattice.nodeCount, 1u);
  MultiresStats st;
  const TraversalCounts closest = countsOf(engine, kUnlabelledRays, &st);
  EXPECT_EQ(closest.rays, 1u);
  EXPECT_EQ(closest.packets, 0u);
  EXPECT_EQ(closest.kdInterior.steps, 0u);  // one patch: the root is its leaf
  EXPECT_EQ(closest.kdLeaves.steps, 1u);
  EXPECT_EQ(closest.boxesTested.steps, 1u);
  EXPECT_EQ(closest.boxesPassed.steps, 1u);
  EXPECT_EQ(closest.windows.steps, 1u);  // a fixed level: one segment
  EXPECT_EQ(closest.latticeNodes.steps, 1u);
  EXPECT_EQ(closest.triangles.steps, 2u);  // the closest hit weighs both halves of the cell
  EXPECT_EQ(closest.blends.steps, 0u);     // a fixed level blends nothing
  for (const TraversalStep& s : kTraversalSteps) EXPECT_EQ((closest.*s.count).lanes, (closest.*s.count).steps) << s.name;

  // Any hit stops at the first crossing: after one triangle where the cell's first half
  // (00, 10, 11) holds the hit, after both where the second does.
  ASSERT_TRUE(engine.occluded(down, RayDifferential{}));
  const bool firstHalf = hit.vertex[1] == 1u;
  const TraversalCounts both = countsOf(engine, kUnlabelledRays, &st);
  EXPECT_EQ(both.rays, 2u);
  EXPECT_EQ(both.triangles.steps - closest.triangles.steps, firstHalf ? 1u : 2u);
  EXPECT_EQ(both.latticeNodes.steps, 2u);
}

// At a finer fixed level the closest hit walks the lattice's BVH to the one leaf holding the
// aimed cell's centre: the nodes and triangles a brute-force descent through every box the ray
// meets counts.
TEST(TraversalCounts, TheTrianglesTestedAreThoseOfTheLatticeLeavesTheRayReaches) {
  MultiresSettings settings = counting();
  settings.fixedLevel = 5;
  settings.gridCells = 0;
  MultiresEngine engine;
  const Scene scene = unitQuad();  // the engine reads it until the frame ends
  engine.build(scene, settings);
  const LevelLattice& lattice = engine.lattice(0, 5);
  ASSERT_GT(lattice.cellCount(), 16u);
  const int row = lattice.row();
  for (const auto& [cu, cv] : {std::pair{0, 0}, {3, 5}, {row - 2, 1}}) {
    const uint32_t v00 = uint32_t(cv * row + cu);
    const Vec3f centre = (lattice.worldPosition(v00) + lattice.worldPosition(v00 + 1) +
                          lattice.worldPosition(v00 + row) + lattice.worldPosition(v00 + row + 1)) * 0.25f;
    const Ray down{centre + Vec3f(0, 0, 2), {0, 0, -1}};
    // Brute force: every node whose box the ray meets below boxes it meets.
    Ray local = down;
    local.origin = down.origin - lattice.origin;
    const Vec3f invDir = reciprocal(down.direction);
    uint64_t nodes = 0, triangles = 0, leaves = 0;
    std::vector<uint32_t> stack{0};
    while (!stack.empty()) {
      const LatticeNode& node = lattice.nodes[stack.back()];
      const uint32_t index = stack.back();
      stack.pop_back();
      float t0, t1;
      if (!intersectBox(node.box, local, invDir, kInfinity, &t0, &t1)) continue;
      ++nodes;
      if (node.right >= 0) {
        stack.push_back(index + 1);
        stack.push_back(uint32_t(node.right));
        continue;
      }
      ++leaves;
      triangles += 2 * uint64_t(node.u1 - node.u0) * uint64_t(node.v1 - node.v0);
    }
    ASSERT_EQ(leaves, 1u) << cu << " " << cv;  // a cell's centre lies in one leaf's box
    MultiresStats st;
    const TraversalCounts before = countsOf(engine, size_t(RayType::Reflection), &st);
    SurfaceHit hit;
    {
      const RayTypeLabel label(RayType::Reflection);
      ASSERT_TRUE(engine.intersect(down, RayDifferential{}, &hit));
    }
    const TraversalCounts after = countsOf(engine, size_t(RayType::Reflection), &st);
    EXPECT_EQ(after.latticeNodes.steps - before.latticeNodes.steps, nodes) << cu << " " << cv;
    EXPECT_EQ(after.triangles.steps - before.triangles.steps, triangles) << cu << " " << cv;
    EXPECT_EQ(after.windows.steps - before.windows.steps, 1u);
  }
}

// Where single rays and packets do the same work, every count's lanes agree: rays that nothing
// blocks (any hit walks on to its end in both) do exactly their scalar work lane by lane, and
// the packets do it in fewer steps.
TEST(TraversalCounts, PacketLanesDoTheSingleRaysWork) {
  const Scene scene = bumpyField(4);
  MultiresSettings settings = counting();
  settings.micropolygonPixels = 1;
  // Shadow rays that end just before the camera ray's hit: through the patch boxes, lattices
  // and triangles near the surface, blocked by none of them (the few another blend blocks are
  // left out).
  Bundles b;
  {
    const Bundles camera = bundlesOverTheField(48);
    MultiresEngine probe;
    MultiresSettings plain = settings;
    plain.countTraversal = false;
    plain.packetWidth = 1;
    probe.build(scene, plain);
    size_t hits = 0;
    for (size_t r = 0; r < camera.rays.size(); ++r) {
      SurfaceHit hit;
      Ray shadow = camera.rays[r];
      if (probe.intersect(shadow, camera.diffs[r], &hit)) shadow.tMax = hit.t * 0.999f, ++hits;
      if (probe.occluded(shadow, camera.diffs[r])) continue;
      b.rays.push_back(shadow);
      b.diffs.push_back(camera.diffs[r]);
    }
    EXPECT_GT(hits, camera.rays.size() / 2);
    EXPECT_GT(b.rays.size(), camera.rays.size() * 9 / 10);
  }
  MultiresSettings single = settings;
  single.packetWidth = 1;
  MultiresEngine alone;
  alone.build(scene, single);
  for (size_t r = 0; r < b.rays.size(); ++r) EXPECT_FALSE(alone.occluded(b.rays[r], b.diffs[r]));
  MultiresStats aloneStats;
  const TraversalCounts want = countsOf(alone, kUnlabelledRays, &aloneStats);
  EXPECT_GT(want.kdInterior.steps, 0u);
  EXPECT_GT(want.boxesPassed.steps, 0u);
  EXPECT_GE(want.windows.steps, want.boxesPassed.steps / 2);
  EXPECT_GT(want.latticeNodes.steps, 0u);
  EXPECT_GT(want.triangles.steps, 0u);
  EXPECT_GT(want.blends.steps, 0u);  // the geomorph path was counted, not only whole levels

  for (int width : {4, 8, 16}) {
    MultiresSettings st = settings;
    st.packetWidth = width;
    MultiresEngine packets;
    packets.build(scene, st);
    constexpr int kBlock = 16;
    uint64_t groups = 0;  // of at most `width` rays: the packets
    for (size_t first = 0; first < b.rays.size(); first += kBlock) {
      const int count = int(std::min(b.rays.size() - first, size_t(kBlock)));
      bool blocked[kBlock];
      packets.occludedPacket(&b.rays[first], &b.diffs[first], count, blocked);
      for (int k = 0; k < count; ++k) EXPECT_FALSE(blocked[k]);
      groups += uint64_t((count + width - 1) / width);
    }
    MultiresStats packetStats;
    const TraversalCounts got = countsOf(packets, kUnlabelledRays, &packetStats);
    const std::string what = "width " + std::to_string(width);
    EXPECT_EQ(got.rays, want.rays) << what;
    EXPECT_EQ(got.packets, groups) << what;
    EXPECT_EQ(want.packets, 0u);
    for (const TraversalStep& s : kTraversalSteps) {
      const WorkCount &g = got.*s.count, &w = want.*s.count;
      EXPECT_EQ(w.lanes, w.steps) << s.name;
      EXPECT_EQ(g.lanes, w.lanes) << what << " " << s.name;
      EXPECT_LE(g.steps, w.steps) << what << " " << s.name;
    }
    // Coherent bundles share their kD nodes and lattice nodes.
    EXPECT_LT(got.kdInterior.steps, want.kdInterior.steps) << what;
    EXPECT_LT(got.latticeNodes.steps, want.latticeNodes.steps) << what;
    // The engine's own packet statistics count the same kD visits.
    EXPECT_EQ(got.kdInterior.steps + got.kdLeaves.steps, packetStats.packetNodes) << what;
    EXPECT_EQ(got.kdInterior.lanes + got.kdLeaves.lanes, packetStats.packetActiveLanes) << what;
  }
}

// Counting is bookkeeping only: the same hits with it on and off, single rays and packets, and
// counts in the bucket of the label around each query.
TEST(TraversalCounts, CountingChangesNoHitAndFollowsTheLabels) {
  const Scene scene = bumpyField(3);
  const Bundles b = bundlesOverTheField(24);
  for (int width : {1, 8}) {
    MultiresSettings plain;
    plain.micropolygonPixels = 1;
    plain.packetWidth = width;
    MultiresEngine off, on;
    off.build(scene, plain);
    on.build(scene, counting(plain));
    const size_t n = b.rays.size();
    std::vector<SurfaceHit> hitsOff(n), hitsOn(n);
    std::vector<char> foundOff(n), foundOn(n);
    for (size_t first = 0; first < n; first += 16) {
      bool f[16];
      off.intersectPacket(&b.rays[first], &b.diffs[first], 16, &hitsOff[first], f);
      for (int k = 0; k < 16; ++k) foundOff[first + k] = f[k];
      const RayTypeLabel label(RayType::Camera);
      on.intersectPacket(&b.rays[first], &b.diffs[first], 16, &hitsOn[first], f);
      for (int k = 0; k < 16; ++k) foundOn[first + k] = f[k];
    }
    int found = 0;
    for (size_t r = 0; r < n; ++r) {
      ASSERT_EQ(foundOn[r], foundOff[r]) << r;
      if (!foundOn[r]) continue;
      ++found;
      EXPECT_EQ(hitsOn[r].t, hitsOff[r].t) << r;
      EXPECT_EQ(hitsOn[r].position, hitsOff[r].position) << r;
      EXPECT_EQ(hitsOn[r].lattice->level, hitsOff[r].lattice->level) << r;
      for (int v = 0; v < 3; ++v) EXPECT_EQ(hitsOn[r].blend[v], hitsOff[r].blend[v]) << r;
      const RayTypeLabel label(RayType::AmbientOcclusion);
      EXPECT_EQ(on.occluded(b.rays[r], b.diffs[r]), off.occluded(b.rays[r], b.diffs[r])) << r;
    }
    EXPECT_GT(found, int(n / 2));
    const MultiresStats st = on.stats();
    EXPECT_EQ(st.traversal[size_t(RayType::Camera)].rays, n);
    EXPECT_EQ(st.traversal[size_t(RayType::AmbientOcclusion)].rays, uint64_t(found));
    EXPECT_EQ(st.traversal[kUnlabelledRays].rays, 0u);
    EXPECT_GT(st.traversal[size_t(RayType::Camera)].triangles.lanes, 0u);
    // An engine that does not count says so and counts nothing.
    const MultiresStats none = off.stats();
    EXPECT_FALSE(none.traversalCounted);
    for (const TraversalCounts& c : none.traversal) {
      EXPECT_EQ(c.rays, 0u);
      expectNoWork(c, "off");
    }
    // A new frame starts from zero.
    on.endFrame();
    EXPECT_EQ(on.stats().traversal[size_t(RayType::Camera)].rays, 0u);
  }
}

TEST(TraversalCounts, LabelsNestAndRestore) {
  EXPECT_EQ(tracedRayType(), kUnlabelledRays);
  {
    const RayTypeLabel outer(RayType::Camera);
    EXPECT_EQ(tracedRayType(), size_t(RayType::Camera));
    {
      const RayTypeLabel inner(RayType::AreaShadow);
      EXPECT_EQ(tracedRayType(), size_t(RayType::AreaShadow));
    }
    EXPECT_EQ(tracedRayType(), size_t(RayType::Camera));
  }
  EXPECT_EQ(tracedRayType(), kUnlabelledRays);
}

TEST(TraversalCounts, TheStatsJsonHasATraversalObjectOnlyWhereTheEngineCounted) {
  EngineStats plain;
  nlohmann::json without = nlohmann::json::object();
  writeEngineStats(plain, &without);
  EXPECT_FALSE(without.contains("traversal"));
  EXPECT_TRUE(without.contains("packet_occupancy"));

  EngineStats counted;
  counted.traversal.emplace();
  TraversalCounts& camera = (*counted.traversal)[size_t(RayType::Camera)];
  camera.rays = 16;
  camera.packets = 2;
  camera.kdInterior = {10, 55};
  camera.triangles = {7, 30};
  nlohmann::json with = nlohmann::json::object();
  writeEngineStats(counted, &with);
  ASSERT_TRUE(with.contains("traversal"));
  const nlohmann::json& t = with["traversal"];
  for (size_t type = 0; type < size_t(RayType::Count); ++type) EXPECT_TRUE(t.contains(rayTypeName(RayType(type))));
  EXPECT_FALSE(t.contains("unlabelled"));  // only where unlabelled queries were counted
  EXPECT_EQ(t["camera"]["rays"], 16);
  EXPECT_EQ(t["camera"]["packets"], 2);
  EXPECT_EQ(t["camera"]["kd_interior"]["steps"], 10);
  EXPECT_EQ(t["camera"]["kd_interior"]["lanes"], 55);
  EXPECT_EQ(t["camera"]["triangles"]["lanes"], 30);
  EXPECT_EQ(t["reflection"]["blends"]["steps"], 0);
}

}  // namespace razor
