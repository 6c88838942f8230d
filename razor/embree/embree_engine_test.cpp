#include "razor/embree/embree_engine.h"

#include <gtest/gtest.h>

#include <cstring>
#include <random>

#include "razor/core/error.h"
#include "razor/testing/uniform_grid_engine.h"
#include "razor/render/camera.h"
#include "razor/scene/generators.h"

namespace razor {

namespace {

struct Rig {
  Scene scene;
  PinholeCamera camera;
  float micropolygonPixels = 4;
  Rig(const std::string& name, int size, int width)
      : scene(generateScene(name, {size, 1})), camera(scene.camera, width, width) {}
  FrameContext context(int width) const {
    FrameContext c;
    c.width = c.height = width;
    c.micropolygonPixels = micropolygonPixels;
    c.threads = 1;
    const float mp = micropolygonPixels;
    const PinholeCamera* cam = &camera;
    c.edgeTarget = [cam, mp](const Bounds3f& region) { return mp * cam->pixelWidthNear(region); };
    c.cameraRay = [cam](float px, float py, Ray* ray, RayDifferential* diff) { cam->generate(px, py, ray, diff); };
    return c;
  }
  GridBuildSettings gridSettings() const {
    GridBuildSettings s;
    const float mp = micropolygonPixels;
    const PinholeCamera* cam = &camera;
    s.edgeTarget = [cam, mp](const Bounds3f& region) { return mp * cam->pixelWidthNear(region); };
    return s;
  }
};

struct Agreement {
  int rays = 0, bothHit = 0, bothMiss = 0, disagree = 0, tOff = 0, occludedOff = 0, materialOff = 0;
};

// Camera rays, then rays from the hit points in random directions (like shadow and AO rays
// leaving the surface by the hit's error bound): both engines must agree on hit or miss, on t,
// and on occlusion.
Agreement compare(const Rig& rig, const Accelerator& razor, const Accelerator& embree, int width, uint64_t seed) {
  Agreement a;
  std::mt19937 rng{uint32_t(seed)};
  std::uniform_real_distribution<float> U(0.f, 1.f);
  for (int k = 0; k < 1500; ++k) {
    Ray ray;
    RayDifferential diff;
    rig.camera.generate(U(rng) * width, U(rng) * width, &ray, &diff);
    for (int bounce = 0; bounce < 2; ++bounce) {
      SurfaceHit hr, he;
      const bool r = razor.intersect(ray, diff, &hr), e = embree.intersect(ray, diff, &he);
      ++a.rays;
      if (r != e) {
        ++a.disagree;
        break;
      }
      if (!r) {
        ++a.bothMiss;
        break;
      }
      ++a.bothHit;
      if (std::abs(hr.t - he.t) > 1e-4f * std::max(1.f, hr.t)) ++a.tOff;
      EXPECT_NEAR(length(he.geometricNormal), 1.f, 1e-4f);
      EXPECT_NEAR(length(he.shadingNormal), 1.f, 1e-4f);
      a.materialOff += hr.material != he.material;
      // A ray leaving the surface: random direction on the side of the incoming ray.
      Vec3f n = hr.geometricNormal;
      if (dot(n, ray.direction) > 0) n = -n;
      const float z = U(rng), phi = 2 * kPi * U(rng), r2 = std::sqrt(std::max(0.f, 1 - z * z));
      Vec3f w(r2 * std::cos(phi), r2 * std::sin(phi), z);
      if (dot(w, n) < 0) w = -w;
      Ray next;
      next.origin = hr.position + n * (maxComponent(hr.positionError) * 4 + 1e-5f * length(hr.position));
      next.direction = w;
      next.tMin = 0;
      next.tMax = 2 + U(rng) * 20;
      if (razor.occluded(next, diff) != embree.occluded(next, diff)) ++a.occludedOff;
      next.tMax = kInfinity;
      ray = next;
    }
  }
  return a;
}

void expectAgreement(const std::string& name, int size, EmbreeGeometry geometry = EmbreeGeometry::Tessellated) {
  const int width = 96;
  Rig rig(name, size, width);
  UniformGridEngine razor;
  razor.build(rig.scene, rig.gridSettings());
  EmbreeSettings settings;
  settings.geometry = geometry;
  EmbreeEngine embree(settings);
  embree.beginFrame(rig.scene, rig.context(width));
  if (geometry == EmbreeGeometry::Tessellated) {
    EXPECT_EQ(embree.buildStats().quads, razor.buildStats().micropolygons);
    EXPECT_EQ(embree.buildStats().basePatches, razor.buildStats().basePatches);
  }
  const Agreement a = compare(rig, razor, embree, width, 7);
  SCOPED_TRACE(name);
  EXPECT_GT(a.bothHit, a.rays / 4);
  // The same triangles, both watertight: disagreements only where rays graze a shared edge
  // or silhouette (a few in a thousand), and none in t beyond rounding.
  const double limit = geometry == EmbreeGeometry::Tessellated ? 0.003 : 0.05;
  EXPECT_LE(a.disagree, limit * a.rays) << a.disagree << " of " << a.rays;
  EXPECT_LE(a.tOff, limit * a.bothHit + (geometry == EmbreeGeometry::Tessellated ? 0 : a.bothHit)) << a.tOff;
  EXPECT_LE(a.occludedOff, limit * a.bothHit + 2) << a.occludedOff << " of " << a.bothHit;
  EXPECT_LE(a.materialOff, limit * a.bothHit) << a.materialOff << " of " << a.bothHit;
  EngineStats stats;
  embree.endFrame(&stats);
  EXPECT_GT(stats.builtMemoryBytes, 0u);
  EXPECT_GT(stats.micropolygons, 0u);
}

}  // namespace

TEST(EmbreeEngine, AgreesWithUniformGridEngineOnCourtyard) { expectAgreement("courtyard", 1); }
TEST(EmbreeEngine, AgreesWithUniformGridEngineOnForest) { expectAgreement("forest", 1); }
TEST(EmbreeEngine, AgreesWithUniformGridEngineOnShadowWall) { expectAgreement("shadow_wall", 1); }
TEST(EmbreeEngine, AgreesWithUniformGridEngineOnDisplacement) { expectAgreement("displacement", 1); }
TEST(EmbreeEngine, SubdivisionSurfacesCloseToRazorsLimitSurface) {
  expectAgreement("forest", 1, EmbreeGeometry::Subdivision);
}

// Hit point and weights on both triangles of a quad's cells, and a triangle stored as a
// degenerate quad (v0, v1, v2, v2): Embree's grid hit maps back to the grid's own triangle.
TEST(EmbreeEngine, GridHitsMapToTheGridsTriangles) {
  Scene scene;
  Material material;
  const int mat = scene.addMaterial(material);
  Mesh m;
  m.name = "quad_and_triangle";
  m.restPositions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {2, 0, 0}};
  m.faceVertexCounts = {4, 3};
  m.faceVertexIndices = {0, 1, 2, 3, 1, 4, 2};
  m.material = mat;
  scene.addNode(Scene::kRoot, "mesh", {}, scene.addMesh(std::move(m)));
  scene.updateWorld();
  FrameContext context;
  context.edgeTarget = [](const Bounds3f&) { return 0.5f; };
  EmbreeEngine embree;
  embree.beginFrame(scene, context);
  UniformGridEngine razor;
  GridBuildSettings gs;
  gs.edgeTarget = context.edgeTarget;
  razor.build(scene, gs);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> U(-0.2f, 2.2f);
  int hits = 0;
  for (int k = 0; k < 2000; ++k) {
    Ray ray;
    const Vec3f target(U(rng), U(rng) * 0.6f, 0);
    ray.origin = Vec3f(0.3f, 0.4f, 2.f);
    ray.direction = target - ray.origin;
    SurfaceHit he, hr;
    const bool e = embree.intersect(ray, {}, &he), r = razor.intersect(ray, {}, &hr);
    ASSERT_EQ(e, r) << target.x << " " << target.y;
    if (!e) continue;
    ++hits;
    EXPECT_NEAR(he.t, hr.t, 1e-5f);
    EXPECT_NEAR(he.position.x, target.x, 2e-5f);
    EXPECT_NEAR(he.position.y, target.y, 2e-5f);
    EXPECT_NEAR(he.position.z, 0.f, 1e-6f);
    EXPECT_LE(std::abs(he.position.z), he.positionError.z + 1e-7f);
    EXPECT_NEAR(he.uv.x, hr.uv.x, 1e-4f);
    EXPECT_NEAR(he.uv.y, hr.uv.y, 1e-4f);
    EXPECT_NEAR(std::abs(he.geometricNormal.z), 1.f, 1e-6f);
    EXPECT_TRUE(embree.occluded(ray, {}));
  }
  EXPECT_GT(hits, 500);
}

// A frame whose tessellation cannot fit in memory is refused before anything is allocated, with
// what it would need (the kernel would otherwise kill the process in the middle of Embree's
// build): 100,000 unit quads at an edge target of 1e-4 (1024 x 1024 cells each, the most a patch
// has) ask for about 10^11 micropolygons, terabytes on any machine.
TEST(EmbreeEngine, RefusesAFrameThatCannotFitInMemory) {
  Scene scene;
  const int mat = scene.addMaterial(Material{});
  Mesh m;
  m.name = "many_quads";
  for (int k = 0; k < 100000; ++k) {
    const float x = float(k % 400) * 2, y = float(k / 400) * 2;
    const int b = int(m.restPositions.size());
    m.restPositions.insert(m.restPositions.end(), {{x, y, 0}, {x + 1, y, 0}, {x + 1, y + 1, 0}, {x, y + 1, 0}});
    m.faceVertexCounts.push_back(4);
    m.faceVertexIndices.insert(m.faceVertexIndices.end(), {b, b + 1, b + 2, b + 3});
  }
  m.material = mat;
  scene.addNode(Scene::kRoot, "mesh", {}, scene.addMesh(std::move(m)));
  scene.updateWorld();
  FrameContext context;
  context.edgeTarget = [](const Bounds3f&) { return 1e-4f; };
  EmbreeEngine embree;
  try {
    embree.beginFrame(scene, context);
    FAIL() << "a frame of about 1e11 micropolygons was accepted";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("104857600000 micropolygon quads"), std::string::npos) << what;
    EXPECT_NE(what.find("GiB of memory available"), std::string::npos) << what;
  }
  EXPECT_LT(embree.memoryBytes(), size_t(1) << 30);  // refused before the grids were laid out
}

// A refit keeps the first frame's topology and moves the vertices: the second frame's hits
// follow the animated scene.
TEST(EmbreeEngine, RefitFollowsTheAnimatedScene) {
  const int width = 64;
  Rig rig("courtyard", 1, width);
  EmbreeSettings refit;
  refit.update = EmbreeUpdate::Refit;
  EmbreeEngine a(refit), b;
  rig.scene.animate(0);
  a.beginFrame(rig.scene, rig.context(width));
  rig.scene.animate(5);
  a.beginFrame(rig.scene, rig.context(width));
  b.beginFrame(rig.scene, rig.context(width));
  EXPECT_TRUE(a.buildStats().refitted);
  EXPECT_FALSE(b.buildStats().refitted);
  int same = 0, total = 0;
  for (int y = 0; y < width; y += 4)
    for (int x = 0; x < width; x += 4) {
      Ray ray;
      RayDifferential diff;
      rig.camera.generate(x + 0.5f, y + 0.5f, &ray, &diff);
      SurfaceHit ha, hb;
      const bool ea = a.intersect(ray, diff, &ha), eb = b.intersect(ray, diff, &hb);
      ++total;
      same += ea == eb && (!ea || std::abs(ha.t - hb.t) < 0.01f * hb.t);
    }
  EXPECT_GE(same, total * 95 / 100);
}

TEST(EmbreeEngine, BadRaysMissQuietly) {
  Rig rig("shadow_wall", 1, 32);
  EmbreeEngine embree;
  embree.beginFrame(rig.scene, rig.context(32));
  const float nan = std::numeric_limits<float>::quiet_NaN();
  Ray ray;
  ray.origin = Vec3f(nan, 0, 0);
  ray.direction = Vec3f(0, 0, 1);
  SurfaceHit hit;
  EXPECT_FALSE(embree.intersect(ray, {}, &hit));
  ray.origin = Vec3f(0, 1, 0);
  ray.direction = Vec3f(0, 0, 0);
  EXPECT_FALSE(embree.intersect(ray, {}, &hit));
  EXPECT_FALSE(embree.occluded(ray, {}));
}

namespace {

template <typename T>
bool sameBits(const T& a, const T& b) {
  return std::memcmp(&a, &b, sizeof(T)) == 0;
}

// Field by field (SurfaceHit has padding), bit for bit.
void expectSameHit(const SurfaceHit& a, const SurfaceHit& b) {
  EXPECT_TRUE(sameBits(a.t, b.t)) << a.t << " " << b.t;
  EXPECT_TRUE(sameBits(a.position, b.position));
  EXPECT_TRUE(sameBits(a.positionError, b.positionError));
  EXPECT_TRUE(sameBits(a.lodSlack, b.lodSlack));
  EXPECT_TRUE(sameBits(a.geometricNormal, b.geometricNormal));
  EXPECT_TRUE(sameBits(a.shadingNormal, b.shadingNormal));
  EXPECT_TRUE(sameBits(a.uv, b.uv));
  EXPECT_EQ(a.material, b.material);
  EXPECT_EQ(a.lattice, b.lattice);
  EXPECT_TRUE(sameBits(a.vertex, b.vertex));
  EXPECT_TRUE(sameBits(a.barycentric, b.barycentric));
  EXPECT_TRUE(sameBits(a.blend, b.blend));
}

// Camera rays in 4x4 pixel blocks (coherent), rays in random directions from random points of
// the scene (incoherent) and rays Embree does not take (at 21 and 22).
void packetTestRays(const Rig& rig, int width, std::vector<Ray>* rays, std::vector<RayDifferential>* diffs) {
  for (int by = 0; by < width; by += 4)
    for (int bx = 0; bx < width; bx += 4)
      for (int y = by; y < by + 4; ++y)
        for (int x = bx; x < bx + 4; ++x) {
          rays->emplace_back();
          diffs->emplace_back();
          rig.camera.generate(x + 0.5f, y + 0.5f, &rays->back(), &diffs->back());
        }
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  const Bounds3f bounds = rig.scene.bounds();
  for (int k = 0; k < 2000; ++k) {
    Ray ray;
    ray.origin = bounds.lower + (bounds.upper - bounds.lower) * Vec3f(U(rng), U(rng), U(rng));
    ray.direction = Vec3f(U(rng) - 0.5f, U(rng) - 0.5f, U(rng) - 0.5f);
    rays->push_back(ray);
    diffs->emplace_back();
  }
  Ray bad;
  bad.origin = Vec3f(std::numeric_limits<float>::quiet_NaN(), 0, 0);
  rays->insert(rays->begin() + 21, bad);
  bad.origin = rig.scene.camera.eye;
  bad.direction = Vec3f(0.f);
  rays->insert(rays->begin() + 22, bad);
  diffs->insert(diffs->begin() + 21, 2, RayDifferential{});
}

// intersectPacket against intersect() (rtcIntersect1) and occludedPacket (rtcOccluded8) against
// occluded() (rtcOccluded1) ray by ray, in packets of 1 to 40 rays (partial packets, several
// calls). Hybrid packets must give the very same hits; coherent ones the same hits up to the
// rounding of Embree's packet kernels; occlusion (always hybrid) the same answers.
void expectPacketsAnswerAsSingleRays(const std::string& name, EmbreeGeometry geometry, EmbreePackets packets) {
  SCOPED_TRACE(testing::Message() << name << (packets == EmbreePackets::Coherent ? " coherent" : " hybrid"));
  const int width = 64;
  Rig rig(name, 1, width);
  EmbreeSettings settings;
  settings.geometry = geometry;
  settings.packets = packets;
  EmbreeEngine embree(settings);
  embree.beginFrame(rig.scene, rig.context(width));
  std::vector<Ray> rays;
  std::vector<RayDifferential> diffs;
  packetTestRays(rig, width, &rays, &diffs);
  const int counts[] = {16, 23, 5, 1, 40, 16, 9};
  int hits = 0, freed = 0, freedBlocked = 0;
  for (size_t first = 0, c = 0; first < rays.size(); first += counts[c], c = (c + 1) % std::size(counts)) {
    const int count = int(std::min(rays.size() - first, size_t(counts[c])));
    SurfaceHit packetHits[40];
    bool found[40];
    embree.intersectPacket(&rays[first], &diffs[first], count, packetHits, found);
    // The same rays as occlusion queries, shortened to end halfway to their hits so that about
    // half of the hitting rays are free (rtcOccluded8 against rtcOccluded1).
    Ray shortened[40];
    bool blocked[40];
    for (int k = 0; k < count; ++k) {
      shortened[k] = rays[first + k];
      if (found[k] && k % 2) shortened[k].tMax = 0.5f * packetHits[k].t;
    }
    embree.occludedPacket(shortened, &diffs[first], count, blocked);
    for (int k = 0; k < count; ++k) {
      SurfaceHit hit;
      const bool single = embree.intersect(rays[first + k], diffs[first + k], &hit);
      ASSERT_EQ(found[k], single) << "ray " << first + k;
      ASSERT_EQ(blocked[k], embree.occluded(shortened[k], diffs[first + k])) << "ray " << first + k;
      if (found[k] && k % 2) ++freed, freedBlocked += blocked[k];
      if (!single) continue;
      ++hits;
      SCOPED_TRACE(testing::Message() << "ray " << first + k);
      const SurfaceHit& p = packetHits[k];
      if (packets == EmbreePackets::Hybrid) {
        expectSameHit(p, hit);
      } else {
        EXPECT_NEAR(p.t, hit.t, 1e-6f * hit.t);
        EXPECT_LE(maxComponent(abs(p.position - hit.position)), 1e-6f * maxComponent(abs(hit.position)));
        EXPECT_EQ(p.material, hit.material);
      }
    }
  }
  EXPECT_GT(hits, width * width / 4);
  EXPECT_LT(freedBlocked, freed);  // the shortened rays are not all blocked
}

}  // namespace

TEST(EmbreeEngine, PacketsAnswerAsSingleRaysOnGrids) {
  for (EmbreePackets packets : {EmbreePackets::Hybrid, EmbreePackets::Coherent}) {
    expectPacketsAnswerAsSingleRays("courtyard", EmbreeGeometry::Tessellated, packets);
    expectPacketsAnswerAsSingleRays("displacement", EmbreeGeometry::Tessellated, packets);
  }
}
TEST(EmbreeEngine, PacketsAnswerAsSingleRaysOnSubdivisionSurfaces) {
  for (EmbreePackets packets : {EmbreePackets::Hybrid, EmbreePackets::Coherent})
    expectPacketsAnswerAsSingleRays("forest", EmbreeGeometry::Subdivision, packets);
}

}  // namespace razor

namespace razor {

// The ISA recorded beside every comparison is the one Embree dispatches to here: the widest of
// Debian's Embree build (SSE2 .. AVX-512) that this CPU has.
TEST(EmbreeIsa, IsTheWidestTheCpuHas) {
  const std::string isa = embreeIsa();
  const bool avx512 = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
                      __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx512bw") &&
                      __builtin_cpu_supports("avx512vl");
  const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi2");
  const char* expected = avx512 ? "avx512" : avx2 ? "avx2" : __builtin_cpu_supports("avx") ? "avx"
                         : __builtin_cpu_supports("sse4.2") ? "sse4.2" : "sse2";
  EXPECT_EQ(isa, expected);
  EXPECT_EQ(std::string(embreeIsa()), isa);  // made once
}

}  // namespace razor
