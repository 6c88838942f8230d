#include "razor/accel/multires_engine.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <random>
#include <thread>

#include "razor/intersect/triangle.h"
#include "razor/testing/uniform_grid_engine.h"
#include "razor/core/stats.h"
#include "razor/render/camera.h"
#include "razor/scene/generators.h"
#include "razor/scene/obj_reader.h"

namespace razor {

namespace {

bool longTests() {
  const char* v = std::getenv("RAZOR_LONG_TESTS");
  return v && std::string(v) == "1";
}

const Vec3f kFarAway{148376, 1234, -223423};

// The surface of the cube [-1, 1]^3 cut into n x n quads per face, vertices shared, faces
// oriented outward; `sphere` puts the vertices on the unit sphere; `jitter` moves each vertex
// radially at random, so the quads are not planar.
Mesh cubeCage(int n, bool sphere, float jitter, uint64_t seed) {
  Mesh m;
  m.name = sphere ? "sphere" : "box";
  std::mt19937_64 rng(seed);
  std::map<std::tuple<int, int, int>, int> index;
  auto vertex = [&](int i, int j, int k) {
    auto [it, fresh] = index.try_emplace({i, j, k}, int(m.restPositions.size()));
    if (fresh) {
      Vec3f p(-1 + 2.f * i / n, -1 + 2.f * j / n, -1 + 2.f * k / n);
      if (sphere) p = normalize(p);
      const float r = 1 + jitter * (float(rng() % 2001) / 1000.f - 1);
      m.restPositions.push_back(p * r);
    }
    return it->second;
  };
  for (int a = 0; a < 3; ++a)
    for (int side : {0, n}) {
      const int b = (a + 1) % 3, c = (a + 2) % 3;
      for (int p = 0; p < n; ++p)
        for (int q = 0; q < n; ++q) {
          int corners[4];
          const int uv[4][2] = {{p, q}, {p + 1, q}, {p + 1, q + 1}, {p, q + 1}};
          for (int k = 0; k < 4; ++k) {
            int coord[3];
            coord[a] = side;
            coord[b] = uv[k][0];
            coord[c] = uv[k][1];
            corners[k] = vertex(coord[0], coord[1], coord[2]);
          }
          if (side == 0) std::swap(corners[1], corners[3]);
          m.faceVertexCounts.push_back(4);
          m.faceVertexIndices.insert(m.faceVertexIndices.end(), corners, corners + 4);
        }
    }
  return m;
}

Scene sceneOf(Mesh mesh, const Transform& place, Displacement displacement = {}) {
  Scene scene;
  Material material;
  material.displacement = displacement;
  mesh.material = scene.addMaterial(material);
  scene.addNode(Scene::kRoot, mesh.name, place, scene.addMesh(std::move(mesh)));
  scene.updateWorld();
  return scene;
}

Displacement waves(float amplitude, float frequency) {
  Displacement d;
  d.kind = Displacement::Kind::Waves;
  d.amplitude = amplitude;
  d.frequency = frequency;
  return d;
}

// Every undirected edge of the cage used by exactly two faces.
bool isClosed(const Mesh& mesh) {
  std::map<std::pair<int, int>, int> uses;
  size_t first = 0;
  for (int count : mesh.faceVertexCounts) {
    for (int k = 0; k < count; ++k) {
      int a = mesh.faceVertexIndices[first + k], b = mesh.faceVertexIndices[first + (k + 1) % count];
      if (a == b) return false;
      uses[{std::min(a, b), std::max(a, b)}]++;
    }
    first += count;
  }
  for (auto& [edge, n] : uses)
    if (n != 2) return false;
  return !uses.empty();
}

float meanWorldEdge(const Scene& scene) {
  double sum = 0;
  size_t n = 0;
  ScenePatchSource source(scene, false);
  for (size_t p = 0; p < source.size(); ++p) {
    const PlanarPatch patch = source.planarPatch(p);
    for (int e = 0; e < 4; ++e) {
      sum += distance(patch.world[kEdgeCorners[e][0]], patch.world[kEdgeCorners[e][1]]);
      ++n;
    }
  }
  return float(sum / double(std::max<size_t>(n, 1)));
}

Vec3f randomDirection(std::mt19937_64& rng) {
  auto uniform = [&] { return float(rng() >> 11) * 0x1.0p-53f; };
  const float z = 1 - 2 * uniform(), phi = 2 * kPi * uniform();
  const float r = std::sqrt(std::max(0.f, 1 - z * z));
  return {r * std::cos(phi), r * std::sin(phi), z};
}

// A differential for a ray from inside a cage of radius about R, of one of four kinds, so that
// the scales met span every level: the scale sweeps several levels along the ray (kind 0),
// stays at a level exactly (1) or between two (2), or grows from an origin footprint in a
// general direction (3).
RayDifferential testDifferential(const Ray& ray, float R, const LevelSet& levels, float m, int kind,
                                 std::mt19937_64& rng) {
  auto uniform = [&] { return float(rng() >> 11) * 0x1.0p-53f; };
  Vec3f e1, e2;
  coordinateSystem(normalize(ray.direction), &e1, &e2);
  RayDifferential d;
  const float L = float(levels.count);
  switch (kind) {
    case 0: {  // lambda(R) anywhere in [-0.5, L - 0.5]: the ray starts at the finest level
      const float lambdaR = -0.5f + L * uniform();
      const float k = levels.e0 / (m * R * std::exp2(lambdaR));
      d.dDirectionX = e1 * k;
      d.dDirectionY = e2 * (k * (1 + uniform()));
      break;
    }
    case 1:
    case 2: {
      const float level = float(int(uniform() * L)) + (kind == 2 ? uniform() : 0.f);
      const float s = levels.e0 / (m * std::exp2(level));
      d.dOriginX = e1 * s;
      d.dOriginY = e2 * (s * 2);
      break;
    }
    default: {
      const float s = levels.e0 / (m * std::exp2(L * uniform()));
      d.dOriginX = randomDirection(rng) * s;
      d.dOriginY = randomDirection(rng) * (s * 3);
      d.dDirectionX = randomDirection(rng) * (s / R * (uniform() * 4 - 2));
      d.dDirectionY = randomDirection(rng) * (s / R);
      d.originScale = s * uniform() * 0.5f;
    }
  }
  return d;
}

struct Tally {
  uint64_t rays = 0, misses = 0;
};

// Rays from points near `center` (inside the closed cage) in random directions: every one must
// hit (closest-hit queries) or be blocked (any-hit queries). `packets`: eight rays at a time
// through intersectPacket and occludedPacket.
Tally shootFromInside(const MultiresEngine& engine, Vec3f center, float jitterRadius, float R,
                      uint64_t rays, uint64_t seed, bool packets = false) {
  std::mt19937_64 rng(seed);
  Tally tally;
  constexpr int kBatch = 8;
  Ray batch[kBatch];
  RayDifferential diffs[kBatch];
  for (uint64_t r = 0; r < rays; ++r) {
    Ray& ray = batch[r % kBatch];
    ray = Ray();
    ray.origin = center + randomDirection(rng) * (jitterRadius * float(rng() % 1000) / 1000.f);
    ray.direction = randomDirection(rng) * (0.5f + float(rng() % 1000) / 500.f);  // not unit
    diffs[r % kBatch] = testDifferential(ray, R / length(ray.direction), engine.levels(),
                                         engine.settings().micropolygonPixels, int(r % 4), rng);
    ++tally.rays;
    // Closest hit and any hit, each for half the rays (of every kind).
    const bool closest = (r / 8) % 2;
    if (!packets) {
      SurfaceHit hit;
      if (!(closest ? engine.intersect(ray, diffs[r % kBatch], &hit) : engine.occluded(ray, diffs[r % kBatch])))
        ++tally.misses;
      continue;
    }
    if (r % kBatch != kBatch - 1) continue;
    SurfaceHit hits[kBatch];
    bool found[kBatch];
    if (closest) engine.intersectPacket(batch, diffs, kBatch, hits, found);
    else engine.occludedPacket(batch, diffs, kBatch, found);
    for (bool f : found) tally.misses += !f;
  }
  return tally;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Segments and the continuous level

TEST(MultiresEngine, CameraRaySegmentsRunFromTheFinestToTheCoarsestLevel) {
  Scene scene = sceneOf(cubeCage(2, false, 0, 1), Transform());
  MultiresEngine engine;
  MultiresSettings settings;
  settings.micropolygonPixels = 4;
  engine.build(scene, settings);
  Camera c;
  c.eye = {0, 0, 6};
  PinholeCamera camera(c, 256, 256);
  Ray ray;
  RayDifferential diff;
  camera.generate(100.5f, 30.25f, &ray, &diff);
  LodSegment segs[kMaxLodSegments];
  const int n = engine.segments(ray, diff, segs);
  ASSERT_EQ(n, kMaxLevels);  // lambda falls from +inf at the eye to -inf at infinity
  EXPECT_EQ(segs[0].fine, kMaxLevels - 1);
  EXPECT_EQ(segs[0].t0, 0.f);
  EXPECT_EQ(segs[n - 1].fine, 0);
  EXPECT_EQ(segs[n - 1].t1, kInfinity);
  for (int k = 0; k + 1 < n; ++k) {
    EXPECT_EQ(segs[k].t1, segs[k + 1].t0);
    EXPECT_EQ(segs[k + 1].fine, segs[k].fine - 1);
    // At the boundary lambda is the integer between the two pairs.
    EXPECT_NEAR(engine.lambda(ray, diff, segs[k].t1), float(segs[k + 1].fine), 1e-4f);
    const float mid = 0.5f * (segs[k].t0 + segs[k].t1);
    EXPECT_GT(engine.lambda(ray, diff, mid), float(segs[k].fine - 1));
    EXPECT_LE(engine.lambda(ray, diff, mid), float(segs[k].fine));
  }
  // lambda at t: the level whose edge is m pixels wide there.
  const float t = 3;
  const float pixel = BeamWidth(ray, diff).at(t);
  EXPECT_NEAR(engine.lambda(ray, diff, t), std::log2(engine.levels().e0 / (4 * pixel)), 1e-4f);
  EXPECT_EQ(engine.levelForScale(pixel), int(std::ceil(std::log2(engine.levels().e0 / (4 * pixel)))));
}

TEST(MultiresEngine, SegmentsKeepTheLevelPairOfEveryPointInside) {
  // General differentials (offset origins: the scale need not grow along the ray): within each
  // segment ceil(lambda) is the segment's fine level, at every sampled point.
  Scene scene = sceneOf(cubeCage(2, false, 0, 1), Transform());
  MultiresEngine engine;
  MultiresSettings settings;
  settings.micropolygonPixels = 1;
  engine.build(scene, settings);
  std::mt19937_64 rng(5);
  int checked = 0, multi = 0;
  for (int r = 0; r < 2000; ++r) {
    Ray ray{randomDirection(rng) * 3, randomDirection(rng) * 2};
    ray.tMax = r % 2 ? kInfinity : 4;
    const RayDifferential diff = testDifferential(ray, 3, engine.levels(), 1, r % 4, rng);
    LodSegment segs[kMaxLodSegments];
    const int n = engine.segments(ray, diff, segs);
    ASSERT_GE(n, 1);
    multi += n > 2;
    EXPECT_EQ(segs[0].t0, ray.tMin);
    EXPECT_EQ(segs[n - 1].t1, ray.tMax);
    for (int k = 0; k < n; ++k) {
      if (k + 1 < n) {
        EXPECT_EQ(segs[k].t1, segs[k + 1].t0);
        EXPECT_NE(segs[k].fine, segs[k + 1].fine);
      }
      const float t1 = std::isfinite(segs[k].t1) ? segs[k].t1 : segs[k].t0 * 4 + 8;
      for (float f : {0.01f, 0.3f, 0.5f, 0.9f, 0.99f}) {
        const float t = segs[k].t0 + (t1 - segs[k].t0) * f;
        const float lambda = engine.lambda(ray, diff, t);
        if (std::abs(lambda - std::round(lambda)) < 1e-3f) continue;  // at a boundary
        EXPECT_EQ(int(std::ceil(lambda)), segs[k].fine) << r << " " << k << " " << t;
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 10000);
  EXPECT_GT(multi, 500);
}

TEST(MultiresEngine, ARayFromTMinSeesWhatTheWholeRaySeesBeyondIt) {
  // tMin only clips a ray: where the ray starts inside a window's overlap past its segment's
  // end, that window's pair still holds (the line from the origin is inside the earlier pair's
  // blend there, and leaves through it). Rays with the crossing that window met beyond its
  // segment must find it again from a start between the segment's end and the crossing.
  Mesh cage = cubeCage(3, true, 0.2f, 7);
  cage.scheme = SubdivisionScheme::CatmullClark;
  const Scene scene = sceneOf(cage, Transform::rotate(31, {1, -2, 3}));
  MultiresEngine engine;
  MultiresSettings settings;
  settings.micropolygonPixels = 1;
  engine.build(scene, settings);
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<float> unit(0, 1);
  int checked = 0;
  for (int r = 0; r < 20000 && checked < 200; ++r) {
    Ray ray;
    ray.origin = randomDirection(rng) * 4;
    ray.direction = normalize(randomDirection(rng) * 0.8f - ray.origin);
    RayDifferential diff;  // a pinhole whose levels change inside the shape
    Vec3f u, v;
    coordinateSystem(ray.direction, &u, &v);
    const float k = std::exp2(-1 - 6 * unit(rng));
    diff.dDirectionX = u * k;
    diff.dDirectionY = v * k;
    std::vector<SurfaceCrossing> all;
    engine.crossings(ray, diff, &all);
    std::sort(all.begin(), all.end(), [](const SurfaceCrossing& a, const SurfaceCrossing& b) { return a.t < b.t; });
    for (const SurfaceCrossing& c : all) {
      if (!(c.t > c.segmentT1)) continue;  // met in its window's overlap past the segment
      Ray clipped = ray;
      clipped.tMin = 0.5f * (c.segmentT1 + c.t);
      const SurfaceCrossing* next = nullptr;
      for (const SurfaceCrossing& x : all)
        if (x.t > clipped.tMin) { next = &x; break; }
      SurfaceHit hit;
      ASSERT_TRUE(engine.intersect(clipped, diff, &hit)) << r;
      EXPECT_NEAR(hit.t, next->t, 1e-6f * next->t) << r;
      ++checked;
    }
  }
  EXPECT_GE(checked, 50);
}

TEST(MultiresEngine, BadRaysMissQuietly) {
  Scene scene = sceneOf(cubeCage(2, false, 0.1f, 1), Transform());
  MultiresEngine engine;
  MultiresSettings settings;
  settings.levels = 6;  // rays without differentials ask for the finest level
  engine.build(scene, settings);
  const float inf = kInfinity, nan = std::numeric_limits<float>::quiet_NaN();
  RayDifferential none, bad;
  bad.dOriginX = {nan, 0, 0};
  bad.dDirectionY = {inf, 0, 0};
  bad.originScale = nan;
  SurfaceHit hit;
  for (const RayDifferential& d : {none, bad}) {
    EXPECT_FALSE(engine.intersect({{nan, 0, 0}, {1, 0, 0}}, d, &hit));
    EXPECT_FALSE(engine.intersect({{0, 0, 0}, {inf, 0, 0}}, d, &hit));
    EXPECT_FALSE(engine.intersect({{0, 0, 0}, {0, 0, 0}}, d, &hit));
    EXPECT_FALSE(engine.intersect({{0, 0, 0}, {1, 0, 0}, 1, 1}, d, &hit));
    EXPECT_FALSE(engine.intersect({{0, 0, 0}, {1, 0, 0}, nan, 5}, d, &hit));
    EXPECT_FALSE(engine.occluded({{0, 0, 0}, {1, 0, 0}, 0, nan}, d));
    EXPECT_TRUE(engine.intersect({{0, 0, 0}, {1, 0.1f, 0.2f}}, d, &hit));  // from inside: hits
    EXPECT_TRUE(engine.occluded({{0, 0, 0}, {1, 0.1f, 0.2f}}, d));
  }
  EXPECT_EQ(engine.lambda({{0, 0, 0}, {1, 0, 0}}, bad, 1), 5.f);
  EXPECT_EQ(engine.lambda({{0, 0, 0}, {1, 0, 0}}, none, 1), 5.f);
}

// ---------------------------------------------------------------------------------------------
// Tunneling (paper Figure 2)

TEST(MultiresEngine, GeomorphingHitsWhereNaiveDiscreteSwitchingTunnels) {
  // A bilinear patch with one corner lifted is curved: level 1 (2 x 2 cells) lies above level 2
  // (4 x 4 cells) everywhere inside. Rays from above switch from wanting level 2 to wanting
  // level 1 halfway between the two surfaces: past level 1 before they want it, and wanting
  // level 1 by the time they would reach level 2.
  for (const Transform& place : {Transform(), Transform::translate({3, -2, 1}) * Transform::rotate(30, {1, 1, 0})}) {
    Mesh patch;
    patch.name = "lifted";
    patch.restPositions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0.8f}, {0, 1, 0}};
    patch.faceVertexCounts = {4};
    patch.faceVertexIndices = {0, 1, 2, 3};
    Scene scene = sceneOf(patch, place);
    MultiresSettings settings;
    settings.levels = 3;
    settings.e0 = 1.5f;  // rates 1, 2, 4
    settings.micropolygonPixels = 1;
    MultiresEngine level0, level1, level2, naive, geomorph;
    settings.fixedLevel = 0;
    level0.build(scene, settings);
    settings.fixedLevel = 1;
    level1.build(scene, settings);
    settings.fixedLevel = 2;
    level2.build(scene, settings);
    settings.fixedLevel = -1;
    settings.mode = LodMode::Naive;
    naive.build(scene, settings);
    settings.mode = LodMode::Geomorph;
    geomorph.build(scene, settings);
    ASSERT_EQ(geomorph.lattice(0, 1).rates.nu, 2);
    ASSERT_EQ(geomorph.lattice(0, 2).rates.nu, 4);

    const Vec3f down = place.vector({0, 0, -1});
    Vec3f e1, e2;
    coordinateSystem(normalize(down), &e1, &e2);
    int rays = 0, naiveMisses = 0, geomorphMisses = 0, between = 0;
    const int n = 64;
    for (int y = 0; y < n; ++y)
      for (int x = 0; x < n; ++x) {
        Ray ray{place.point({(x + 0.5f) / n, (y + 0.5f) / n, 2}), down};
        SurfaceHit h0, h1, h2;
        RayDifferential none;
        if (!level0.intersect(ray, none, &h0) || !level1.intersect(ray, none, &h1) ||
            !level2.intersect(ray, none, &h2))
          continue;
        if (!(h2.t - h1.t > 1e-3f)) continue;  // where the two levels (nearly) agree
        // lambda(t) = log2(E_0 / (k t)) = 1 halfway between the surfaces.
        const float tb = 0.5f * (h1.t + h2.t);
        RayDifferential diff;
        diff.dDirectionX = e1 * (settings.e0 / (2 * tb));
        diff.dDirectionY = e2 * (settings.e0 / (2 * tb));
        ++rays;
        SurfaceHit h;
        naiveMisses += !naive.intersect(ray, diff, &h) || !naive.occluded(ray, diff);
        if (!geomorph.intersect(ray, diff, &h) || !geomorph.occluded(ray, diff)) {
          ++geomorphMisses;
        } else {
          between += h.t >= h0.t * (1 - 1e-5f) && h.t <= h2.t * (1 + 1e-5f);
        }
      }
    RecordProperty("rays", rays);
    RecordProperty("naive_misses", naiveMisses);
    RecordProperty("geomorph_misses", geomorphMisses);
    std::printf("tunneling: %d rays, naive switching misses %d, geomorphing misses %d\n", rays,
                naiveMisses, geomorphMisses);
    EXPECT_GT(rays, n * n / 2);
    EXPECT_EQ(naiveMisses, rays);  // every one of these rays tunnels through both levels
    EXPECT_EQ(geomorphMisses, 0);
    // The blends of pairs (1, 2) and (0, 1) lie between levels 0 and 2.
    EXPECT_EQ(between, rays);
  }
}

// ---------------------------------------------------------------------------------------------
// Watertightness

namespace {

struct Shape {
  std::string name;
  Mesh mesh;
  Displacement displacement;
  Vec3f inside{0.f};  // object space, well inside every level
  float jitterRadius = 0.2f;
};

// `rays` in all, over two placements (near the origin and about 2.6e5 from it) and two level
// configurations; `overlap` < 0 keeps the engine's default.
void expectWatertight(const Shape& shape, uint64_t rays, float overlap = -1, Tally* total = nullptr,
                      bool expectNoMisses = true) {
  for (bool far : {false, true}) {
    const Transform place = far ? Transform::translate(kFarAway) * Transform::rotate(40, {1, 3, 2})
                                : Transform::rotate(40, {1, 3, 2});
    Scene scene = sceneOf(shape.mesh, place, shape.displacement);
    const float R = 0.5f * length(scene.bounds().diagonal());
    // All 14 levels, E_0 such that the finest level has about 32 cells per cage edge (the upper
    // levels are the cage itself and share it), then 8 levels from the scene's diagonal.
    for (int config = 0; config < 2; ++config) {
      MultiresSettings settings;
      settings.micropolygonPixels = 1;
      if (overlap >= 0) settings.segmentOverlap = overlap;
      if (config == 0) {
        settings.levels = kMaxLevels;
        settings.e0 = meanWorldEdge(scene) * 256;
      } else {
        settings.levels = 8;
      }
      MultiresEngine engine;
      engine.build(scene, settings);
      const Tally t = shootFromInside(engine, place.point(shape.inside), shape.jitterRadius, R,
                                      rays / 4, 17 + config + (far ? 100 : 0));
      if (total) { total->rays += t.rays; total->misses += t.misses; }
      if (expectNoMisses) {
        EXPECT_EQ(t.misses, 0u) << shape.name << (far ? " far away" : " at the origin") << ", config "
                                << config << ": " << t.misses << " of " << t.rays << " rays missed";
      }
      const MultiresStats st = engine.stats();
      std::printf("%-28s %-9s %2d levels: %6llu rays, %llu misses; %llu lattices, %llu micropolygons\n",
                  shape.name.c_str(), far ? "far" : "origin", engine.levels().count,
                  (unsigned long long)t.rays, (unsigned long long)t.misses,
                  (unsigned long long)st.lattices, (unsigned long long)st.micropolygons);
    }
  }
}

uint64_t raysPerShape() { return longTests() ? 1000000 : 100000; }

}  // namespace

TEST(MultiresWatertight, DisplacedBoxOfNonPlanarQuads) {
  expectWatertight({"box", cubeCage(3, false, 0.15f, 5), waves(0.04f, 0.9f)}, raysPerShape());
}

TEST(MultiresWatertight, SphereLikeCage) {
  expectWatertight({"sphere", cubeCage(5, true, 0.1f, 9), {}}, raysPerShape());
}

TEST(MultiresWatertight, CatmullClarkCages) {
  // The same two cages as Catmull-Clark surfaces (catmull_clark.h), the box displaced.
  Mesh box = cubeCage(3, false, 0.15f, 5), sphere = cubeCage(5, true, 0.1f, 9);
  box.scheme = sphere.scheme = SubdivisionScheme::CatmullClark;
  expectWatertight({"catmull-clark box", box, waves(0.04f, 0.9f)}, raysPerShape() / 2);
  expectWatertight({"catmull-clark sphere", sphere, {}}, raysPerShape() / 2);
}

TEST(MultiresWatertight, OpenSubdivCorpusCagesAsBilinear) {
  const std::filesystem::path dir = std::filesystem::path(RAZOR_SOURCE_DIR) / ".." / "shared" / "corpus" / "opensubdiv";
  if (!std::filesystem::exists(dir)) GTEST_SKIP() << dir << " is absent";
  std::vector<std::filesystem::path> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir))
    if (entry.path().extension() == ".obj") files.push_back(entry.path());
  std::sort(files.begin(), files.end());
  int shapes = 0;
  for (const auto& file : files) {
    Mesh mesh;
    try {
      mesh = readObj(file.string(), SubdivisionScheme::Bilinear, file.stem().string());
    } catch (const std::exception&) {
      continue;
    }
    if (!isClosed(mesh)) continue;
    // A point inside: the vertices' centroid, when a ray cast from it in many directions meets
    // the cage an odd number of times (brute force over the cage's triangles) and it keeps a
    // distance from the cage.
    Vec3f c(0.f);
    for (Vec3f p : mesh.positions) c += p;
    c = c / float(mesh.positions.size());
    const float diag = length(mesh.objectBounds.diagonal());
    bool inside = true;
    std::mt19937_64 rng(3);
    for (int k = 0; k < 16 && inside; ++k) {
      Ray probe{c, randomDirection(rng)};
      const WatertightRay w(probe);
      int crossings = 0;
      for (const QuadPatch& q : mesh.patches) {
        const Vec3f p0 = mesh.positions[q.v[0]], p1 = mesh.positions[q.v[1]], p2 = mesh.positions[q.v[2]],
                    p3 = mesh.positions[q.v[3]];
        TriangleHit th;
        crossings += intersectTriangle(w, p0, p1, p2, 0, kInfinity, &th);
        if (q.v[2] != q.v[3]) crossings += intersectTriangle(w, p0, p2, p3, 0, kInfinity, &th);
        for (Vec3f p : {p0, p1, p2, p3}) inside &= distance(p, c) > 0.05f * diag;
      }
      inside &= crossings % 2 == 1;
    }
    if (!inside) continue;
    ++shapes;
    expectWatertight({file.stem().string(), mesh, {}, c, 0.01f * diag}, raysPerShape());
  }
  EXPECT_GT(shapes, 3);
  std::printf("corpus: %d closed cages with a known inside point\n", shapes);
}

// How much segment overlap the seams between level pairs need (see MultiresSettings::
// segmentOverlap): misses per overlap on the two procedural cages. Long: RAZOR_LONG_TESTS=1.
TEST(MultiresWatertight, SeamOverlapSweep) {
  if (!longTests()) GTEST_SKIP() << "set RAZOR_LONG_TESTS=1";
  for (float overlap : {0.f, 1.f / 256, 1.f / 64, 1.f / 32, 1.f / 16, 1.f / 8, 1.f / 4}) {
    Tally box, sphere;
    expectWatertight({"box", cubeCage(3, false, 0.15f, 5), waves(0.04f, 0.9f)}, 400000, overlap, &box, false);
    expectWatertight({"sphere", cubeCage(5, true, 0.1f, 9), {}}, 400000, overlap, &sphere, false);
    std::printf("SWEEP overlap %g: box %llu/%llu sphere %llu/%llu\n", overlap, (unsigned long long)box.misses,
                (unsigned long long)box.rays, (unsigned long long)sphere.misses, (unsigned long long)sphere.rays);
    if (overlap == MultiresSettings{}.segmentOverlap) {
      EXPECT_EQ(box.misses, 0u);  // the default closes every seam these rays meet
      EXPECT_EQ(sphere.misses, 0u);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Agreement with the eager engine

TEST(MultiresEngine, AFixedLevelHitsWhatTheEagerEngineHits) {
  for (int variant = 0; variant < 4; ++variant) {
    const bool displaced = variant % 2, catmullClark = variant >= 2;
    Mesh cage = cubeCage(3, true, 0.1f, 4);
    if (catmullClark) cage.scheme = SubdivisionScheme::CatmullClark;
    Scene scene = sceneOf(cage, Transform::translate({10, -3, 7}), displaced ? waves(0.03f, 1.7f) : Displacement{});
    const float diag = length(scene.bounds().diagonal());
    for (int level : {0, 2, 4, 6}) {
      MultiresSettings settings;
      settings.fixedLevel = level;
      MultiresEngine multires;
      multires.build(scene, settings);
      const float E = multires.levels().threshold(level);
      EXPECT_EQ(multires.levels().e0, diag);
      GridBuildSettings eagerSettings;
      eagerSettings.edgeTarget = [E](const Bounds3f&) { return E; };
      UniformGridEngine eager;
      eager.build(scene, eagerSettings);
      EXPECT_EQ(multires.stats().micropolygons, 0u);  // nothing made before a ray asks
      std::mt19937_64 rng(level);
      int hits = 0;
      for (int r = 0; r < 4000; ++r) {
        // From a sphere around the cage toward points near it.
        Ray ray;
        ray.origin = Vec3f(10, -3, 7) + randomDirection(rng) * 4;
        ray.direction = Vec3f(10, -3, 7) + randomDirection(rng) * 1.2f - ray.origin;
        RayDifferential diff;
        SurfaceHit a, b;
        const bool ha = eager.intersect(ray, diff, &a), hb = multires.intersect(ray, diff, &b);
        ASSERT_EQ(ha, hb) << r << " variant " << variant << " level " << level;
        EXPECT_EQ(eager.occluded(ray, diff), multires.occluded(ray, diff));
        if (!ha) continue;
        ++hits;
        EXPECT_EQ(a.t, b.t);
        EXPECT_EQ(a.position, b.position);
        EXPECT_EQ(a.positionError, b.positionError);
        EXPECT_EQ(a.geometricNormal, b.geometricNormal);
        EXPECT_EQ(a.uv, b.uv);
        EXPECT_EQ(a.material, b.material);
        // Displaced lattices take normals from their micro-geometry over the whole patch, grids
        // over each 8 x 8 grid: the same where a patch is a single grid, but for the lattice's
        // packing of its normals (PackedNormal: within 1e-4 rad).
        if (!displaced || level <= 4) {
          EXPECT_LT(length(a.shadingNormal - b.shadingNormal), 1e-4f);  // unit vectors: about the angle
        } else {
          EXPECT_GT(dot(a.shadingNormal, b.shadingNormal), 0.9f);
        }
      }
      EXPECT_GT(hits, 1000);
      // The eager engine tessellated everything; the lazy one only what rays met.
      EXPECT_LE(multires.stats().micropolygons, eager.buildStats().micropolygons);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Laziness and threads

TEST(MultiresEngine, ARayThatHitsOnePatchMakesLatticesForThatPatchOnly) {
  // Twelve separate displaced quads in a row along x.
  Mesh quads;
  quads.name = "quads";
  for (int q = 0; q < 12; ++q) {
    const float x = 3.f * q;
    const int b = int(quads.restPositions.size());
    quads.restPositions.insert(quads.restPositions.end(), {{x, 0, 0}, {x + 1, 0, 0}, {x + 1, 1, 0.3f}, {x, 1, 0}});
    quads.faceVertexCounts.push_back(4);
    quads.faceVertexIndices.insert(quads.faceVertexIndices.end(), {b, b + 1, b + 2, b + 3});
  }
  Scene scene = sceneOf(quads, Transform(), waves(0.05f, 2));
  MultiresEngine engine;
  MultiresSettings settings;
  settings.micropolygonPixels = 1;
  engine.build(scene, settings);
  ASSERT_EQ(engine.patchCount(), 12u);
  EXPECT_EQ(engine.stats().lattices, 0u);
  // Down onto quad 7, its scale sweeping levels along the way.
  Ray ray{{21.5f, 0.5f, 3}, {0, 0, -1}};
  RayDifferential diff;
  diff.dDirectionX = {engine.levels().e0 / (std::exp2(6.5f) * 3), 0, 0};
  diff.dDirectionY = diff.dDirectionX * 2;
  SurfaceHit hit;
  ASSERT_TRUE(engine.intersect(ray, diff, &hit));
  const MultiresStats st = engine.stats();
  EXPECT_EQ(st.patchesTouched, 1u);
  EXPECT_GE(st.lattices, 1u);
  EXPECT_LE(st.lattices, 3u);  // the level pair around the hit, maybe one more in the overlap
  for (uint32_t p = 0; p < 12; ++p)
    for (int l = 0; l < kMaxLevels; ++l) {
      if (p == 7) continue;
      EXPECT_FALSE(engine.hasLattice(p, l)) << p << " " << l;
    }
  uint64_t perLevel = 0;
  for (uint64_t n : st.latticesPerLevel) perLevel += n;
  EXPECT_EQ(perLevel, st.lattices);
  EXPECT_GT(st.micropolygons, 0u);
  EXPECT_GT(st.latticeBytes, st.vertices * 32);
  // A new frame starts with nothing.
  engine.endFrame();
  EXPECT_EQ(engine.stats().lattices, 0u);
  EXPECT_FALSE(engine.hasLattice(7, 6));
}

TEST(MultiresEngine, FourThreadsRacingOnTheSamePatchesGetTheSingleThreadHits) {
  Scene scene = sceneOf(cubeCage(3, false, 0.15f, 5), Transform::translate(kFarAway), waves(0.04f, 0.9f));
  MultiresSettings settings;
  settings.micropolygonPixels = 1;
  settings.e0 = meanWorldEdge(scene) * 128;
  const int rays = 5000;
  std::vector<Ray> rs(rays);
  std::vector<RayDifferential> ds(rays);
  {
    MultiresEngine probe;
    probe.build(scene, settings);
    std::mt19937_64 rng(11);
    for (int r = 0; r < rays; ++r) {
      rs[r] = {kFarAway + randomDirection(rng) * 0.1f, randomDirection(rng)};
      ds[r] = testDifferential(rs[r], 1, probe.levels(), 1, r % 4, rng);
    }
  }
  // Every thread traces every ray, each in its own order: all race for the same lattices.
  auto run = [&](MultiresEngine& engine, int threads) {
    std::vector<std::vector<SurfaceHit>> out(threads, std::vector<SurfaceHit>(rays));
    std::vector<std::thread> pool;
    for (int k = 0; k < threads; ++k)
      pool.emplace_back([&, k] {
        for (int i = 0; i < rays; ++i) {
          const int r = int((uint64_t(i) * 7919 + uint64_t(k) * 4099) % rays);
          if (!engine.intersect(rs[r], ds[r], &out[k][r])) out[k][r].t = -1;
        }
      });
    for (auto& t : pool) t.join();
    return out;
  };
  MultiresEngine one, four;
  one.build(scene, settings);
  four.build(scene, settings);
  const auto a = run(one, 1);
  const auto b = run(four, 4);
  for (int k = 0; k < 4; ++k)
    for (int r = 0; r < rays; ++r) {
      ASSERT_EQ(a[0][r].t, b[k][r].t) << r;
      EXPECT_EQ(a[0][r].position, b[k][r].position);
      EXPECT_EQ(a[0][r].shadingNormal, b[k][r].shadingNormal);
      EXPECT_EQ(a[0][r].uv, b[k][r].uv);
      EXPECT_GT(a[0][r].t, 0);  // from inside the closed box: every ray hits
    }
  const MultiresStats s1 = one.stats(), s4 = four.stats();
  EXPECT_EQ(s1.lattices, s4.lattices);  // each made once, never twice
  EXPECT_EQ(s1.micropolygons, s4.micropolygons);
  EXPECT_EQ(s1.sharedLattices, s4.sharedLattices);
  EXPECT_EQ(s1.patchesTouched, s4.patchesTouched);
  EXPECT_EQ(s4.trees, 1);

  // Per-thread trees (the paper's choice): the same hits; four trees, each expanded by its own
  // thread as far as the rays took it (here every thread traced every ray: four times the
  // shared tree's nodes), while the lattices stay shared and are made once.
  MultiresSettings perThread = settings;
  perThread.perThreadTrees = true;
  MultiresEngine own;
  own.build(scene, perThread);
  const auto c = run(own, 4);
  for (int k = 0; k < 4; ++k)
    for (int r = 0; r < rays; ++r) {
      ASSERT_EQ(a[0][r].t, c[k][r].t) << r;
      EXPECT_EQ(a[0][r].position, c[k][r].position);
    }
  const MultiresStats sp = own.stats();
  EXPECT_EQ(sp.trees, 4);
  EXPECT_EQ(sp.tree.nodes, 4 * s1.tree.nodes);
  EXPECT_EQ(sp.tree.expanded, 4 * s1.tree.expanded);
  EXPECT_EQ(sp.lattices, s1.lattices);
  EXPECT_DOUBLE_EQ(own.sahCost(), one.sahCost());
  EXPECT_GT(own.memoryBytes(), one.memoryBytes());
}

// Packets (issue 4 item 5): every width gives every lane exactly the scalar hit (distance,
// position, normals, uv, the vertices and geomorph weights shading reads) and the scalar any-hit
// answer, for divergent rays and for coherent bundles like a pixel block's camera rays, on a
// displaced curved cage where the rays blend level pairs; dead lanes and partial packets
// included.
namespace {

// Rays that meet every level and every blend of a scene around kFarAway: divergent ones from
// inside (every kind of differential) and camera 4 x 4 pixel blocks from outside, a few dead
// ones, and shadow-ray copies of them, about half of which are blocked.
struct TestRays {
  std::vector<Ray> rays, shadow;
  std::vector<RayDifferential> diffs;
};

TestRays testRays(const Scene& scene, const MultiresSettings& settings) {
  TestRays t;
  MultiresEngine probe;
  probe.build(scene, settings);
  std::mt19937_64 rng(23);
  for (int r = 0; r < 3000; ++r) {  // divergent: from inside, every level blend
    t.rays.push_back({kFarAway + randomDirection(rng) * 0.1f, randomDirection(rng)});
    t.diffs.push_back(testDifferential(t.rays.back(), 1, probe.levels(), 1, r % 4, rng));
  }
  for (int bundle = 0; bundle < 60; ++bundle) {  // coherent: a camera's 4 x 4 pixel block
    const Vec3f eye = kFarAway + randomDirection(rng) * 6.f, at = kFarAway + randomDirection(rng) * 0.5f;
    Vec3f e1, e2;
    coordinateSystem(normalize(at - eye), &e1, &e2);
    const float pixel = 0.0005f * float(1 + bundle % 6);
    for (int y = 0; y < 4; ++y)
      for (int x = 0; x < 4; ++x) {
        Ray ray{eye, normalize(at - eye) + (e1 * float(x) + e2 * float(y)) * pixel};
        RayDifferential d;
        d.dDirectionX = e1 * pixel;
        d.dDirectionY = e2 * pixel;
        t.rays.push_back(ray);
        t.diffs.push_back(d);
      }
  }
  t.rays[5].direction = Vec3f(0.f);  // dead lanes: no hit, not blocked
  t.rays[9].tMax = t.rays[9].tMin;
  t.rays[3001].origin.x = std::numeric_limits<float>::quiet_NaN();
  // Shadow-ray limits for the any-hit half: about half the rays blocked.
  t.shadow = t.rays;
  for (size_t r = 0; r < t.shadow.size(); ++r) t.shadow[r].tMax = r % 2 ? 0.08f : 12.f;
  return t;
}

// What one engine finds for TestRays, ray by ray.
struct TestHits {
  std::vector<SurfaceHit> hits;
  std::vector<char> found, blocked;
};

TestHits traceOneByOne(const MultiresEngine& engine, const TestRays& t) {
  TestHits h;
  h.hits.resize(t.rays.size());
  h.found.resize(t.rays.size());
  h.blocked.resize(t.rays.size());
  for (size_t r = 0; r < t.rays.size(); ++r) {
    h.found[r] = engine.intersect(t.rays[r], t.diffs[r], &h.hits[r]);
    h.blocked[r] = engine.occluded(t.shadow[r], t.diffs[r]);
  }
  return h;
}

// The same through intersectPacket and occludedPacket, in uneven batches.
TestHits traceInPackets(const MultiresEngine& engine, const TestRays& t) {
  TestHits h;
  h.hits.resize(t.rays.size());
  h.found.resize(t.rays.size());
  h.blocked.resize(t.rays.size());
  for (size_t first = 0; first < t.rays.size();) {
    const int n = std::min<int>(int(1 + (first * 5) % 19), int(t.rays.size() - first));
    bool got[19], gotBlocked[19];
    engine.intersectPacket(&t.rays[first], &t.diffs[first], n, &h.hits[first], got);
    engine.occludedPacket(&t.shadow[first], &t.diffs[first], n, gotBlocked);
    for (int k = 0; k < n; ++k) h.found[first + k] = got[k], h.blocked[first + k] = gotBlocked[k];
    first += size_t(n);
  }
  return h;
}

// Every ray's result equal to the bit (hits of another engine: the same level's lattice, not
// the same copy). At most `maxTies` hits may be another triangle at exactly the same distance
// (where two blended surfaces meet at a segment seam, the one tested first wins).
void expectSameHits(const TestHits& got, const TestHits& want, const std::string& what, int maxTies = 0) {
  int ties = 0;
  for (size_t r = 0; r < want.found.size(); ++r) {
    ASSERT_EQ(got.found[r], want.found[r]) << what << " ray " << r;
    ASSERT_EQ(got.blocked[r], want.blocked[r]) << what << " ray " << r;
    if (!want.found[r]) continue;
    const SurfaceHit &a = got.hits[r], &b = want.hits[r];
    ASSERT_EQ(a.t, b.t) << what << " ray " << r;
    ASSERT_TRUE(a.lattice && b.lattice);
    if (a.lattice->level != b.lattice->level || a.vertex[0] != b.vertex[0] || a.vertex[1] != b.vertex[1] ||
        a.vertex[2] != b.vertex[2]) {
      ++ties;
      continue;
    }
    EXPECT_EQ(a.position, b.position);
    EXPECT_EQ(a.geometricNormal, b.geometricNormal);
    EXPECT_EQ(a.shadingNormal, b.shadingNormal);
    EXPECT_EQ(a.uv, b.uv);
    EXPECT_EQ(a.material, b.material);
    for (int v = 0; v < 3; ++v) {
      EXPECT_EQ(a.blend[v], b.blend[v]);
      EXPECT_EQ(a.barycentric[v], b.barycentric[v]);
    }
  }
  EXPECT_LE(ties, maxTies) << what;
}

Scene wavyCage() { return sceneOf(cubeCage(3, false, 0.15f, 5), Transform::translate(kFarAway), waves(0.04f, 0.9f)); }

MultiresSettings wavyCageSettings(const Scene& scene) {
  MultiresSettings settings;
  settings.micropolygonPixels = 1;
  settings.e0 = meanWorldEdge(scene) * 128;
  return settings;
}

}  // namespace

TEST(MultiresEngine, PacketsGiveEveryLaneTheScalarHit) {
  const Scene scene = wavyCage();
  const MultiresSettings settings = wavyCageSettings(scene);
  const TestRays rays = testRays(scene, settings);
  MultiresEngine scalar;
  MultiresSettings single = settings;
  single.packetWidth = 1;
  scalar.build(scene, single);
  const TestHits want = traceOneByOne(scalar, rays);
  int found = 0, blocked = 0, blended = 0;
  for (size_t r = 0; r < rays.rays.size(); ++r) {
    found += want.found[r];
    blocked += want.blocked[r];
    if (want.found[r] && want.hits[r].blend[0] > 0 && want.hits[r].blend[0] < 1) ++blended;
  }
  EXPECT_GT(found, 3500);
  EXPECT_GT(blocked, 1000);
  EXPECT_LT(blocked, int(rays.rays.size()) - 1000);
  EXPECT_GT(blended, 300);  // the geomorph path is exercised, not only whole levels

  for (int width : {4, 8, 16}) {
    MultiresSettings st = settings;
    st.packetWidth = width;
    MultiresEngine engine;
    engine.build(scene, st);
    expectSameHits(traceInPackets(engine, rays), want, "width " + std::to_string(width));
    const MultiresStats ms = engine.stats();
    EXPECT_EQ(ms.packetWidth, width);
    EXPECT_GT(double(ms.packetActiveLanes) / (double(ms.packetNodes) * width), 1.0 / width);
    EXPECT_GT(ms.packetSingleLaneNodes, 0u);  // divergent lanes went on alone
    EXPECT_LT(ms.packetSingleLaneNodes, ms.packetNodes);
  }
}

// The merged multi-scale tree (paper 4.2.1) is an acceleration structure only: with grids of any
// size, single rays and packets, every hit is the bit-exact hit of the tree whose patches serve
// every level with their whole lattices (gridCells 0).
TEST(MultiresEngine, TheMultiScaleTreeFindsThePatchLatticeHits) {
  const Scene scene = wavyCage();
  MultiresSettings settings = wavyCageSettings(scene);
  const TestRays rays = testRays(scene, settings);
  settings.gridCells = 0;
  settings.packetWidth = 1;
  MultiresEngine reference;
  reference.build(scene, settings);
  const TestHits want = traceOneByOne(reference, rays);
  EXPECT_EQ(reference.stats().tree.multiScaleLeaves, 0u);
  EXPECT_EQ(reference.stats().tree.levelSubtrees, 0u);
  uint64_t subtreesBefore = ~uint64_t(0);
  for (int cells : {1, 16, 256}) {
    for (int width : {1, 8}) {
      MultiresSettings st = settings;
      st.gridCells = cells;
      st.packetWidth = width;
      MultiresEngine engine;
      engine.build(scene, st);
      const std::string what = "grid cells " + std::to_string(cells) + " width " + std::to_string(width);
      // Ties: the multi-scale walk tests a seam's two level pairs in another order.
      expectSameHits(width == 1 ? traceOneByOne(engine, rays) : traceInPackets(engine, rays), want, what,
                     int(rays.rays.size() / 200));
      const MultiresStats ms = engine.stats();
      // The finer levels' subtrees were built and walked: smaller grids, more of them.
      EXPECT_GT(ms.tree.multiScaleLeaves, 0u) << what;
      EXPECT_GT(ms.tree.levelSubtrees, 0u) << what;
      EXPECT_GE(ms.tree.levelItems, ms.tree.levelSubtrees) << what;
      EXPECT_EQ(ms.levelGrids, ms.tree.levelItems) << what;
      if (width == 1) {
        EXPECT_LT(ms.tree.levelSubtrees, subtreesBefore) << what;
        subtreesBefore = ms.tree.levelSubtrees;
      }
    }
  }
  // An eager build expands the base tree alone: which finer levels a frame needs, only its rays
  // know, so their subtrees stay lazy (and are not pending work).
  MultiresSettings eager = settings;
  eager.gridCells = 16;
  eager.build.lazy = false;
  MultiresEngine engine;
  engine.build(scene, eager);
  MultiresStats before = engine.stats();
  EXPECT_EQ(before.tree.pending, 0u);
  EXPECT_GT(before.tree.multiScaleLeaves, 0u);
  EXPECT_EQ(before.tree.levelSubtrees, 0u);
  EXPECT_EQ(before.levelGrids, 0u);
  expectSameHits(traceOneByOne(engine, rays), want, "eager", int(rays.rays.size() / 200));
  EXPECT_GT(engine.stats().tree.levelSubtrees, 0u);
}

// A multi-scale tree keeps its watertightness: rays from inside closed cages all hit with grids
// of one lattice BVH leaf each (the most cuts between grids).
TEST(MultiresWatertight, TheSmallestGridsStayWatertight) {
  const Scene scene = sceneOf(cubeCage(3, true, 0.2f, 11), Transform::translate(kFarAway), waves(0.05f, 1.3f));
  MultiresSettings settings;
  settings.micropolygonPixels = 1;
  settings.e0 = meanWorldEdge(scene) * 256;
  settings.gridCells = 1;
  for (int width : {1, 8}) {
    settings.packetWidth = width;
    MultiresEngine engine;
    engine.build(scene, settings);
    const Tally t = shootFromInside(engine, kFarAway, 0.05f, 1, 40000, 77, width > 1);
    EXPECT_EQ(t.misses, 0u) << "of " << t.rays << " rays, width " << width;
    EXPECT_GT(engine.stats().tree.levelSubtrees, 0u);
  }
}

// ---------------------------------------------------------------------------------------------
// Uniform LOD

TEST(MultiresEngine, UniformLevelTessellatesTheNearestVisibleGeometryCorrectly) {
  // A plane at distance 5 and a box at distance 2 in front of the camera.
  Scene scene = sceneOf(cubeCage(1, false, 0, 1), Transform::translate({0, 0, -2}) * Transform::scale(Vec3f(0.25f)));
  Mesh plane;
  plane.name = "plane";
  plane.restPositions = {{-10, -10, -5}, {10, -10, -5}, {10, 10, -5}, {-10, 10, -5}};
  plane.faceVertexCounts = {4};
  plane.faceVertexIndices = {0, 1, 2, 3};
  scene.addNode(Scene::kRoot, "plane", {}, scene.addMesh(plane));
  scene.updateWorld();
  Camera c;
  c.eye = {0, 0, 0};
  c.target = {0, 0, -1};
  const PinholeCamera camera(c, 128, 128);
  // Without the multi-scale tree (gridCells 0) a uniform frame makes its one level alone; with
  // it, the levels between the base leaves' and that one too (each level's subtree is built
  // over its own grids), never a finer one.
  for (int cells : {0, 64}) {
    MultiresSettings settings;
    settings.micropolygonPixels = 2;
    settings.gridCells = cells;
    MultiresEngine engine;
    engine.build(scene, settings);
    const int level = engine.uniformLevel(128, 128, [&](float x, float y, Ray* r, RayDifferential* d) {
      camera.generate(x, y, r, d);
    });
    // The box's front face is at distance 1.75 along the view axis; off-axis probes see it a
    // little farther along their rays but with a narrower beam.
    const int expected = engine.levelForScale(camera.pixelWidthAt(1.75f));
    EXPECT_GE(level, expected);
    EXPECT_LE(level, expected + 1);
    EXPECT_EQ(engine.stats().latticesPerLevel[0], engine.stats().lattices);  // probes: the cage only
    // In uniform mode every ray meets that level alone.
    engine.setFixedLevel(level);
    Ray ray;
    RayDifferential diff;
    camera.generate(64, 64, &ray, &diff);
    SurfaceHit hit;
    ASSERT_TRUE(engine.intersect(ray, diff, &hit));
    EXPECT_EQ(hit.lattice->level, level);
    EXPECT_GT(engine.stats().latticesPerLevel[level], 0u);
    int between = 0;
    for (int l = 1; l < kMaxLevels; ++l) {
      if (l == level) continue;
      if (cells > 0 && l < level) between += int(engine.stats().latticesPerLevel[l] > 0);
      else EXPECT_EQ(engine.stats().latticesPerLevel[l], 0u) << l;
    }
    if (cells > 0) EXPECT_GT(between, 0);  // the box's patches are one grid up to a level below
    EXPECT_GT(level, engine.levelForScale(camera.pixelWidthAt(5.f)));
  }
}

// ---------------------------------------------------------------------------------------------
// Against the eager engine on a generated scene (long: RAZOR_LONG_TESTS=1)

namespace {

struct FrameRun {
  double seconds = 0, buildSeconds = 0;
  uint64_t micropolygons = 0, bytes = 0, hits = 0, blocked = 0;
};

// One frame at 1 sample per pixel: camera rays, and per hit one shadow ray to each quad light
// whose differentials span a 4 x 4 sample grid on the light from the camera ray's footprint
// (what the integrator will pass once shadow rays carry their level of detail).
FrameRun traceFrame(const Scene& scene, const PinholeCamera& camera, const Accelerator& engine) {
  FrameRun run;
  for (int y = 0; y < scene.film.height; ++y)
    for (int x = 0; x < scene.film.width; ++x) {
      Ray ray;
      RayDifferential diff;
      camera.generate(x + 0.5f, y + 0.5f, &ray, &diff);
      SurfaceHit h;
      if (!engine.intersect(ray, diff, &h)) continue;
      ++run.hits;
      for (const QuadLight& light : scene.quadLights) {
        const Vec3f target = light.corner + light.edge0 * 0.37f + light.edge1 * 0.61f;
        Vec3f n = h.geometricNormal;
        if (dot(n, target - h.position) < 0) n = -n;
        Ray shadow;
        shadow.origin = h.position + n * (maxComponent(h.positionError) * 8 + 1e-4f);
        shadow.direction = target - shadow.origin;
        shadow.tMax = 1 - 1e-4f;
        RayDifferential sd;
        sd.dDirectionX = light.edge0 * 0.25f;
        sd.dDirectionY = light.edge1 * 0.25f;
        sd.originScale = BeamWidth(ray, diff).at(h.t);
        run.blocked += engine.occluded(shadow, sd);
      }
    }
  return run;
}

}  // namespace

TEST(MultiresEngine, ShadowWallAgainstTheEagerEngine) {
  if (!longTests()) GTEST_SKIP() << "set RAZOR_LONG_TESTS=1";
  const Scene scene = generateScene("shadow_wall", {1, 1});
  const PinholeCamera camera(scene.camera, scene.film.width, scene.film.height);
  const float m = 4;  // balanced quality
  MultiresSettings settings;
  settings.micropolygonPixels = m;
  int uniform = 0;
  {
    MultiresEngine probe;
    probe.build(scene, settings);
    uniform = probe.uniformLevel(scene.film.width, scene.film.height,
                                 [&](float x, float y, Ray* r, RayDifferential* d) { camera.generate(x, y, r, d); });
  }
  auto median = [](std::vector<FrameRun> runs) {
    std::sort(runs.begin(), runs.end(), [](const FrameRun& a, const FrameRun& b) { return a.seconds < b.seconds; });
    return runs[1];
  };
  std::vector<FrameRun> eagerRuns, adaptiveRuns, uniformRuns;
  for (int k = 0; k < 3; ++k) {
    {
      Stopwatch clock;
      UniformGridEngine eager;
      GridBuildSettings s;
      s.edgeTarget = [&](const Bounds3f& b) { return m * camera.pixelWidthNear(b); };
      eager.build(scene, s);
      const double build = clock.seconds();
      FrameRun run = traceFrame(scene, camera, eager);
      run.seconds = clock.seconds();
      run.buildSeconds = build;
      run.micropolygons = eager.buildStats().micropolygons;
      run.bytes = eager.memoryBytes();
      eagerRuns.push_back(run);
    }
    for (int mode = 0; mode < 2; ++mode) {
      Stopwatch clock;
      MultiresEngine engine;
      MultiresSettings s = settings;
      s.fixedLevel = mode == 0 ? -1 : uniform;
      engine.build(scene, s);
      const double build = clock.seconds();
      FrameRun run = traceFrame(scene, camera, engine);
      run.seconds = clock.seconds();
      run.buildSeconds = build;
      run.micropolygons = engine.stats().micropolygons;
      run.bytes = engine.memoryBytes();
      (mode == 0 ? adaptiveRuns : uniformRuns).push_back(run);
    }
  }
  const FrameRun eager = median(eagerRuns), adaptive = median(adaptiveRuns), uni = median(uniformRuns);
  for (auto [name, r] : {std::pair{"eager", eager}, {"adaptive", adaptive}, {"uniform", uni}})
    std::printf("%-8s frame %.3f s (build %.3f s), %llu micropolygons, %.1f MB, %llu hits, %llu blocked\n", name,
                r.seconds, r.buildSeconds, (unsigned long long)r.micropolygons, r.bytes / 1e6,
                (unsigned long long)r.hits, (unsigned long long)r.blocked);
  std::printf("uniform level %d\n", uniform);
  EXPECT_LT(adaptive.micropolygons * 2, eager.micropolygons);
  EXPECT_LT(adaptive.micropolygons * 2, uni.micropolygons);
  EXPECT_NEAR(double(adaptive.hits), double(eager.hits), 0.001 * double(eager.hits));
  EXPECT_NEAR(double(adaptive.blocked), double(eager.blocked), 0.01 * double(eager.blocked));
}

}  // namespace razor
