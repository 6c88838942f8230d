// Split-phase shading against hit-point shading, the effect set's promise (an effect the scene
// lacks costs no rays and no lookups), texture errors, the thin-lens camera and the presets.
#include <gtest/gtest.h>

#include <OpenImageIO/imageio.h>

#include <cmath>

#include "razor/accel/engine_factory.h"
#include "razor/accel/frame_engine.h"
#include "razor/embree/embree_engine.h"
#include "razor/core/error.h"
#include "razor/render/camera.h"
#include "razor/render/quality.h"
#include "razor/scene/effects.h"
#include "razor/shade/integrator.h"
#include "razor/testing/temp_dir.h"

namespace razor {

namespace {

// A smooth colour texture (one slow sine per channel) and a bump map of gentle ridges, small.
void writeTextures(const std::string& colour, const std::string& bump) {
  const int n = 64;
  std::vector<float> c(size_t(n) * n * 3), b(size_t(n) * n);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      const float u = (x + 0.5f) / n, v = (y + 0.5f) / n;
      float* p = &c[(size_t(y) * n + x) * 3];
      p[0] = 0.5f + 0.4f * std::sin(2 * kPi * u);
      p[1] = 0.5f + 0.4f * std::sin(2 * kPi * v);
      p[2] = 0.3f;
      b[size_t(y) * n + x] = 0.5f + 0.5f * std::sin(2 * kPi * (u + v));
    }
  for (auto [file, data, channels] : {std::tuple{colour, c.data(), 3}, std::tuple{bump, b.data(), 1}}) {
    auto out = OIIO::ImageOutput::create(file);
    ASSERT_TRUE(out);
    ASSERT_TRUE(out->open(file, OIIO::ImageSpec(n, n, channels, OIIO::TypeDesc::FLOAT)));
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, data));
    out->close();
  }
}

// A textured, bump-mapped floor (uv repeating twice over it) under a quad light and a sky,
// seen at a slant.
Scene texturedFloor(const std::string& colour, const std::string& bump) {
  Scene scene;
  Material m;
  m.name = "floor";
  m.texture = colour;
  m.bumpTexture = bump;
  m.bumpScale = 0.05f;
  scene.addMaterial(m);
  Mesh mesh;
  mesh.name = "floor";
  mesh.restPositions = {{-2, 0, -2}, {2, 0, -2}, {2, 0, 2}, {-2, 0, 2}};
  mesh.uvs = {{0, 0}, {2, 0}, {2, 2}, {0, 2}};
  mesh.faceVertexCounts = {4};
  mesh.faceVertexIndices = {0, 3, 2, 1};
  mesh.faceUvIndices = {0, 3, 2, 1};
  scene.addNode(Scene::kRoot, "floor", {}, scene.addMesh(mesh));
  scene.quadLights.push_back({{-0.5f, 3, -0.5f}, {1, 0, 0}, {0, 0, 1}, Vec3f(20.f)});
  scene.settings.background = Vec3f(0.2f);
  scene.camera.eye = {0, 2.5f, 3.5f};
  scene.camera.target = {0, 0, 0};
  scene.camera.fovYDegrees = 50;
  scene.updateWorld();
  return scene;
}

struct Render {
  std::vector<Vec3f> pixels;
  ThreadCounters counters;
  size_t phaseOneGrids = 0;
};

Render render(Scene& scene, ShadingMode mode, int size, int spp, float micropolygonPixels, int shadowRays = 4,
              std::unique_ptr<FrameEngine> engine = makeMultiresFrameEngine(true)) {
  const PinholeCamera camera(scene.camera, size, size);
  FrameContext context;
  context.width = context.height = size;
  context.micropolygonPixels = micropolygonPixels;
  context.edgeTarget = [&](const Bounds3f& r) { return micropolygonPixels * camera.pixelWidthNear(r); };
  context.cameraRay = [&](float px, float py, Ray* ray, RayDifferential* diff) { camera.generate(px, py, ray, diff); };
  engine->beginFrame(scene, context);
  ShadingSettings shading;
  shading.shadowRaysPerLight = shadowRays;
  shading.aoRays = 2;
  shading.mode = mode;
  Render out;
  {
    const Integrator integrator(scene, *engine, EffectSet::fromScene(scene), shading);
    for (int y = 0; y < size; ++y)
      for (int x = 0; x < size; ++x) {
        Vec3f sum(0.f);
        for (int s = 0; s < spp; ++s) {
          SampleStream stream(uint32_t(y * size + x), uint32_t(s), 3);
          const float fx = stream.next(), fy = stream.next();
          Ray ray;
          RayDifferential diff;
          camera.generate(x + fx, y + fy, &ray, &diff);
          sum += integrator.radiance(ray, diff, stream, out.counters);
        }
        out.pixels.push_back(sum / float(spp));
      }
    out.phaseOneGrids = integrator.phaseOne().gridCount();
  }
  EngineStats stats;
  engine->endFrame(&stats);
  return out;
}

double mean(const std::vector<Vec3f>& p) {
  double s = 0;
  for (Vec3f v : p) s += (v.x + v.y + v.z) / 3;
  return s / double(p.size());
}

double meanAbsDifference(const std::vector<Vec3f>& a, const std::vector<Vec3f>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += (std::abs(a[i].x - b[i].x) + std::abs(a[i].y - b[i].y) + std::abs(a[i].z - b[i].z)) / 3;
  return s / double(a.size());
}

class TexturedScene : public ::testing::Test {
 protected:
  void SetUp() override {
    colour_ = dir_.path("colour.exr");
    bump_ = dir_.path("bump.exr");
    writeTextures(colour_, bump_);
  }
  testing_support::TempDir dir_;
  std::string colour_, bump_;
};

}  // namespace

TEST_F(TexturedScene, SplitAndHitPointShadingAgreeOnTheImage) {
  Scene scene = texturedFloor(colour_, bump_);
  // Small micropolygons (2 px): the grid's band limit is close to the pixel's.
  const Render split = render(scene, ShadingMode::Split, 48, 2, 2);
  const Render hit = render(scene, ShadingMode::HitPoint, 48, 2, 2);
  const double m = mean(hit.pixels);
  ASSERT_GT(m, 0.05);
  // The same samples and rays, different shading points: within 3% of the mean on average.
  EXPECT_LT(meanAbsDifference(split.pixels, hit.pixels), 0.03 * m);
  EXPECT_NEAR(mean(split.pixels), m, 0.01 * m);
  // Split shading ran phase one (no shader at hits); hit-point shading the reverse.
  EXPECT_GT(split.counters.phaseOneVertices, 0u);
  EXPECT_EQ(split.counters.shaderEvaluations, 0u);
  EXPECT_EQ(hit.counters.phaseOneVertices, 0u);
  EXPECT_EQ(hit.counters.shaderEvaluations, 3 * hit.counters.shadedHits);  // bump: three per hit
  // Each lattice is shaded once per frame, whatever the number of rays that strike it.
  EXPECT_EQ(split.counters.phaseOneGrids, split.phaseOneGrids);
}

TEST_F(TexturedScene, SplitShadingEvaluatesTheShaderAtFarFewerPointsWhenMicropolygonsAreLarge) {
  Scene scene = texturedFloor(colour_, bump_);
  // 8-pixel micropolygons, 4 samples per pixel (the shadow and AO rays' hits are not shaded).
  const Render split = render(scene, ShadingMode::Split, 32, 4, 8, 1);
  const Render hit = render(scene, ShadingMode::HitPoint, 32, 4, 8, 1);
  const double pixels = 32.0 * 32.0;
  const double splitPerPixel = double(split.counters.phaseOneVertices) / pixels;
  const double hitPerPixel = double(hit.counters.shaderEvaluations) / pixels;
  EXPECT_GE(hitPerPixel, 3 * 4 * 0.5);  // most pixels see the floor
  // Measured: 0.77 vs 7.7 (one lattice vertex per 64 pixels' area, plus coarse points and the
  // borders a small image makes large).
  EXPECT_LT(splitPerPixel, 0.2 * hitPerPixel) << splitPerPixel << " vs " << hitPerPixel;
  EXPECT_LT(split.counters.textureLookups, hit.counters.textureLookups / 5);
}

TEST_F(TexturedScene, EffectsTheSceneLacksCostNothing) {
  // Textures and bump switched off: no lookups, no phase one, in either mode.
  Scene plain = texturedFloor(colour_, bump_);
  plain.settings.effects = {{"textures", false}, {"bump", false}};
  for (ShadingMode mode : {ShadingMode::Split, ShadingMode::HitPoint}) {
    const Render r = render(plain, mode, 16, 1, 4);
    EXPECT_EQ(r.counters.textureLookups, 0u);
    EXPECT_EQ(r.counters.phaseOneVertices, 0u);
    EXPECT_EQ(r.counters.shaderEvaluations, 0u);
    // No mirrors, no Schlick coats, no point lights: none of their rays.
    EXPECT_EQ(r.counters.rays[size_t(RayType::Reflection)], 0u);
    EXPECT_EQ(r.counters.rays[size_t(RayType::PointShadow)], 0u);
    EXPECT_GT(r.counters.rays[size_t(RayType::AreaShadow)], 0u);
    EXPECT_GT(r.counters.rays[size_t(RayType::AmbientOcclusion)], 0u);
    EXPECT_EQ(r.counters.effectCycles[size_t(EffectTimer::Reflection)], 0u);
    EXPECT_EQ(r.counters.effectCycles[size_t(EffectTimer::HardShadows)], 0u);
  }
  // No area light and no sky: no area-light rays, no AO rays; a point light: hard shadows.
  Scene dark = texturedFloor(colour_, bump_);
  dark.quadLights.clear();
  dark.settings.background = Vec3f(0.f);
  dark.pointLights.push_back({{0, 3, 0}, Vec3f(10.f)});
  const Render r = render(dark, ShadingMode::Split, 16, 1, 4);
  EXPECT_EQ(r.counters.rays[size_t(RayType::AreaShadow)], 0u);
  EXPECT_EQ(r.counters.rays[size_t(RayType::AmbientOcclusion)], 0u);
  EXPECT_GT(r.counters.rays[size_t(RayType::PointShadow)], 0u);
  EXPECT_EQ(r.counters.effectCycles[size_t(EffectTimer::SoftShadows)], 0u);
  EXPECT_GT(r.counters.textureLookups, 0u);
  // A mirror: reflection rays.
  Scene mirror = texturedFloor(colour_, bump_);
  mirror.materials[0].type = MaterialType::Mirror;
  const Render rm = render(mirror, ShadingMode::Split, 16, 1, 4);
  EXPECT_GT(rm.counters.rays[size_t(RayType::Reflection)], 0u);
}

TEST_F(TexturedScene, AnUnreadableTextureNamesTheFileAndTheMaterial) {
  Scene scene = texturedFloor(colour_, dir_.write("broken.exr", "not an image"));
  try {
    TextureMaps maps(scene, EffectSet::fromScene(scene));
    FAIL() << "expected razor::Error";
  } catch (const Error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("broken.exr"), std::string::npos) << what;
    EXPECT_NE(what.find("'floor'"), std::string::npos) << what;
  }
  // With bump mapping switched off the broken map is never opened.
  scene.settings.effects = {{"bump", false}};
  EXPECT_NO_THROW(TextureMaps(scene, EffectSet::fromScene(scene)));
}

TEST(BumpedNormal, AFlatHeightFieldKeepsTheNormalAndASlopeTiltsIt) {
  const Vec3f n(0, 0, 1), tu(0.1f, 0, 0), tv(0, 0.1f, 0);
  const Vec3f flat = bumpedNormal(n, tu, tv, 0, 0);
  EXPECT_NEAR(flat.z, 1, 1e-6);
  // Height rising 0.1 over the 0.1 span along u: the normal leans 45 degrees toward -u.
  const Vec3f tilted = bumpedNormal(n, tu, tv, 0.1f, 0);
  EXPECT_NEAR(tilted.x, -std::sqrt(0.5f), 1e-5);
  EXPECT_NEAR(tilted.z, std::sqrt(0.5f), 1e-5);
}

TEST(ThinLens, RaysFromEveryLensPointMeetOnThePlaneOfFocus) {
  Camera c;
  c.eye = {0, 0, 5};
  c.target = {0, 0, 0};
  c.aperture = 0.2f;
  c.focusDistance = 4;
  const PinholeCamera camera(c, 64, 64);
  Ray pin;
  RayDifferential pinDiff;
  camera.generate(10.5f, 20.5f, &pin, &pinDiff);
  const Vec3f focus = pin.at(4);  // direction has unit z-component: the plane z = 1
  for (float u : {0.1f, 0.5f, 0.9f})
    for (float v : {0.2f, 0.7f}) {
      Ray ray;
      RayDifferential diff;
      camera.generate(10.5f, 20.5f, u, v, &ray, &diff);
      EXPECT_LE(distance(ray.origin, c.eye), 0.2f + 1e-5f);
      const Vec3f p = ray.at(4);
      EXPECT_NEAR(distance(p, focus), 0, 1e-4);
      // The neighbour ray keeps the lens point and meets the pinhole neighbour at focus.
      const Vec3f neighbour = ray.origin + diff.dOriginX + (ray.direction + diff.dDirectionX) * 4;
      const Vec3f pinNeighbour = pin.origin + (pin.direction + pinDiff.dDirectionX) * 4;
      EXPECT_NEAR(distance(neighbour, pinNeighbour), 0, 1e-4);
    }
  // Aperture 0 is the pinhole, and only an aperture calls for the effect.
  Scene scene;
  EXPECT_FALSE(EffectSet::fromScene(scene).depthOfField);
  scene.camera.aperture = 0.1f;
  EXPECT_TRUE(EffectSet::fromScene(scene).depthOfField);
}

TEST(Quality, TheBatchPresetIsTheFigure7Configuration) {
  const QualityPreset& q = qualityPreset("batch");
  EXPECT_EQ(q.samplesPerPixel, 16);
  EXPECT_EQ(q.samplesPerPixel * q.shadowRaysPerLight, 96);  // shadow rays per pixel per light
  EXPECT_NEAR(q.micropolygonPixels * q.micropolygonPixels, 2, 1e-5);
  EXPECT_THROW(qualityPreset("ultra"), Error);
}

// The counters say which way each point was shaded: a split variant shades at the hit where the
// engine names no grid (the Embree twin), so the stats report what ran, not what was asked. An
// untextured material has no surface shader: neither counts it.
TEST_F(TexturedScene, CountersSayWhichModeShadedThePoints) {
  Scene plain = texturedFloor("", "");
  const Render none = render(plain, ShadingMode::Split, 8, 1, 4);
  EXPECT_EQ(none.counters.pointsShadedSplit + none.counters.pointsShadedAtHit, 0u);
  Scene scene = texturedFloor(colour_, bump_);
  const Render split = render(scene, ShadingMode::Split, 16, 1, 4);
  EXPECT_GT(split.counters.pointsShadedSplit, 0u);
  EXPECT_EQ(split.counters.pointsShadedAtHit, 0u);
  const Render atHit = render(scene, ShadingMode::HitPoint, 16, 1, 4);
  EXPECT_EQ(atHit.counters.pointsShadedSplit, 0u);
  EXPECT_GT(atHit.counters.pointsShadedAtHit, 0u);
  EXPECT_EQ(atHit.counters.pointsShadedAtHit, split.counters.pointsShadedSplit);  // the same points
  const Render embree = render(scene, ShadingMode::Split, 16, 1, 4, 4, makeEmbreeFrameEngine({}));
  EXPECT_EQ(embree.counters.pointsShadedSplit, 0u);
  EXPECT_GT(embree.counters.pointsShadedAtHit, 0u);
}

}  // namespace razor

namespace razor {

namespace {

// A Lambertian floor, a mirror wall and a Schlick box under two quad lights (one dark), a point
// light and a sky: every term a hit's shading has, reflections included.
Scene everyTermScene() {
  Scene scene;
  Material floor;
  floor.name = "floor";
  floor.albedo = Vec3f(0.7f, 0.6f, 0.5f);
  const int floorMaterial = scene.addMaterial(floor);
  Material mirror;
  mirror.name = "mirror";
  mirror.type = MaterialType::Mirror;
  mirror.reflectance = Vec3f(0.9f);
  const int mirrorMaterial = scene.addMaterial(mirror);
  Material coat;
  coat.name = "coat";
  coat.type = MaterialType::Schlick;
  coat.albedo = Vec3f(0.3f, 0.5f, 0.7f);
  coat.reflectance = Vec3f(0.04f);
  const int coatMaterial = scene.addMaterial(coat);
  auto quad = [&](const char* name, std::vector<Vec3f> corners, int material) {
    Mesh mesh;
    mesh.name = name;
    mesh.restPositions = std::move(corners);
    mesh.faceVertexCounts = {4};
    mesh.faceVertexIndices = {0, 1, 2, 3};
    mesh.material = material;
    scene.addNode(Scene::kRoot, name, {}, scene.addMesh(mesh));
  };
  quad("floor", {{-3, 0, -3}, {-3, 0, 3}, {3, 0, 3}, {3, 0, -3}}, floorMaterial);
  quad("mirror", {{-3, 0, -2}, {3, 0, -2}, {3, 3, -2}, {-3, 3, -2}}, mirrorMaterial);
  quad("coat", {{-1, 0.5f, 0}, {-1, 0.5f, 1}, {0, 1.5f, 1}, {0, 1.5f, 0}}, coatMaterial);
  scene.quadLights.push_back({{-0.5f, 3, -0.5f}, {1, 0, 0}, {0, 0, 1}, Vec3f(20.f)});
  scene.quadLights.push_back({{1.5f, 3, 0.5f}, {0, 0, 1}, {1, 0, 0}, Vec3f(0.f)});  // dark: no rays
  scene.quadLights.push_back({{0.5f, 2.5f, 1.5f}, {0.5f, 0, 0}, {0, 0, 0.5f}, Vec3f(30.f, 20.f, 10.f)});
  scene.pointLights.push_back({{1.5f, 2, 1}, Vec3f(4.f)});
  scene.settings.background = Vec3f(0.3f);
  scene.camera.eye = {0, 2, 4};
  scene.camera.target = {0, 0.5f, -1};
  scene.camera.fovYDegrees = 60;
  scene.updateWorld();
  return scene;
}

// A frame of size x size pixels through `camera` (kept by reference), micropolygons a pixel wide.
FrameContext pinholeContext(const PinholeCamera& camera, int size) {
  FrameContext context;
  context.width = context.height = size;
  context.edgeTarget = [&camera](const Bounds3f& r) { return camera.pixelWidthNear(r); };
  context.cameraRay = [&camera](float px, float py, Ray* ray, RayDifferential* diff) { camera.generate(px, py, ray, diff); };
  return context;
}

}  // namespace

// Integrator::shade of a batch (the renderer's camera packets) traces the hits' shadow and AO
// rays together, grouped across hits: each hit's radiance must be the one of shading it alone,
// bit for bit, with the same rays counted. 37 rays: two full batches of 16 and a partial one,
// misses among them; Razor's engine and the Embree tracer (rtcOccluded8 against rtcOccluded1).
TEST(Integrator, ABatchOfHitsShadesEachHitAsItAlone) {
  Scene scene = everyTermScene();
  const int size = 24;
  const PinholeCamera camera(scene.camera, size, size);
  const FrameContext context = pinholeContext(camera, size);
  EmbreeSettings embree;
  embree.packets = EmbreePackets::Hybrid;
  std::unique_ptr<FrameEngine> engines[] = {makeMultiresFrameEngine(true), makeEmbreeFrameEngine(embree)};
  for (auto& engine : engines) {
    SCOPED_TRACE(engine->name());
    engine->beginFrame(scene, context);
    EffectSet effects = EffectSet::fromScene(scene);
    ASSERT_TRUE(effects.softShadows && effects.hardShadows && effects.ambientOcclusion && effects.mirror && effects.glossy);
    ShadingSettings shading;
    shading.shadowRaysPerLight = 6;
    shading.aoRays = 3;
    {
      const Integrator integrator(scene, *engine, effects, shading);
      constexpr int kRays = 37;
      Ray rays[kRays];
      RayDifferential diffs[kRays];
      SurfaceHit hits[kRays];
      const SurfaceHit* hitOf[kRays];
      std::vector<SampleStream> batchStreams, aloneStreams;
      int missed = 0;
      for (int k = 0; k < kRays; ++k) {
        // Pixels along a diagonal band, one in nine from the sky above the scene.
        const float px = float((k * 7) % size) + 0.5f, py = k % 9 == 0 ? 0.5f : float(size / 2 + (k * 5) % (size / 2));
        camera.generate(px, py, &rays[k], &diffs[k]);
        hitOf[k] = engine->intersect(rays[k], diffs[k], &hits[k]) ? &hits[k] : nullptr;
        missed += hitOf[k] == nullptr;
        batchStreams.emplace_back(uint32_t(k), 0u, 5);
        aloneStreams.emplace_back(uint32_t(k), 0u, 5);
      }
      EXPECT_GT(missed, 0);
      EXPECT_LT(missed, kRays / 2);
      SampleStream* streamOf[kRays];
      for (int k = 0; k < kRays; ++k) streamOf[k] = &batchStreams[size_t(k)];
      Vec3f batch[kRays];
      ThreadCounters batchCounters, aloneCounters;
      integrator.shade(kRays, rays, diffs, hitOf, streamOf, batchCounters, batch);
      int lit = 0;
      for (int k = 0; k < kRays; ++k) {
        const Vec3f alone = integrator.shade(rays[k], diffs[k], hitOf[k], aloneStreams[size_t(k)], aloneCounters);
        EXPECT_EQ(std::memcmp(&alone, &batch[k], sizeof(Vec3f)), 0)
            << "ray " << k << ": alone " << alone.x << " " << alone.y << " " << alone.z << ", in the batch " << batch[k].x
            << " " << batch[k].y << " " << batch[k].z;
        lit += maxComponent(alone) > 0;
      }
      EXPECT_GT(lit, kRays / 2);
      for (size_t type = 0; type < batchCounters.rays.size(); ++type)
        EXPECT_EQ(batchCounters.rays[type], aloneCounters.rays[type]) << rayTypeName(RayType(type));
      EXPECT_GT(batchCounters.rays[size_t(RayType::AreaShadow)], 0u);
      EXPECT_GT(batchCounters.rays[size_t(RayType::PointShadow)], 0u);
      EXPECT_GT(batchCounters.rays[size_t(RayType::AmbientOcclusion)], 0u);
      EXPECT_GT(batchCounters.rays[size_t(RayType::Reflection)], 0u);
    }
    EngineStats stats;
    engine->endFrame(&stats);
  }
}

// The trace time's lazy-build part (ThreadCounters::lazyBuildCycles): Razor's lazy engine builds
// its kD nodes and lattices inside the first queries that reach them, so part of their cycles is
// building, never more than the queries took; an engine built in beginFrame (the Embree tracer)
// builds nothing inside them.
TEST(Integrator, TraceTimeSaysWhatALazyEngineBuiltInsideItsQueries) {
  Scene scene = everyTermScene();
  const int size = 16;
  const PinholeCamera camera(scene.camera, size, size);
  const FrameContext context = pinholeContext(camera, size);
  std::unique_ptr<FrameEngine> engines[] = {makeMultiresFrameEngine(true), makeEmbreeFrameEngine({})};
  for (auto& engine : engines) {
    SCOPED_TRACE(engine->name());
    const bool lazy = &engine == &engines[0];
    engine->beginFrame(scene, context);
    ThreadCounters counters;
    {
      const Integrator integrator(scene, *engine, EffectSet::fromScene(scene), ShadingSettings{});
      for (int k = 0; k < size * size; k += 3) {
        Ray ray;
        RayDifferential diff;
        camera.generate(float(k % size) + 0.5f, float(k / size) + 0.5f, &ray, &diff);
        SampleStream stream(uint32_t(k), 0u, 1);
        integrator.radiance(ray, diff, stream, counters);
      }
    }
    EXPECT_GT(counters.traceCycles, 0u);
    if (lazy) {
      EXPECT_GT(counters.lazyBuildCycles, 0u);
      EXPECT_LT(counters.lazyBuildCycles, counters.traceCycles);
    } else {
      EXPECT_EQ(counters.lazyBuildCycles, 0u);
    }
    EngineStats stats;
    engine->endFrame(&stats);
  }
}

}  // namespace razor
