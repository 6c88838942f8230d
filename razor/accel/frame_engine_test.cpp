#include "razor/accel/engine_factory.h"
#include "razor/accel/frame_engine.h"
#include "razor/render/frame_stats.h"
#include "razor/testing/uniform_grid_engine.h"

#include <gtest/gtest.h>

#include <cmath>

#include "razor/render/camera.h"
#include "razor/scene/effects.h"
#include "razor/scene/generators.h"
#include "razor/shade/integrator.h"

namespace razor {

namespace {

struct FrameImage {
  std::vector<Vec3f> pixels;
  FrameStats stats;
};

// Renders `scene` at width x height with one sample per pixel through `engine` and the
// renderer's integrator, on this thread.
FrameImage renderWith(FrameEngine& engine, Scene& scene, int width, int height, int spp = 1) {
  const PinholeCamera camera(scene.camera, width, height);
  FrameContext context;
  context.width = width;
  context.height = height;
  context.micropolygonPixels = 4;
  context.edgeTarget = [&](const Bounds3f& region) { return 4 * camera.pixelWidthNear(region); };
  context.cameraRay = [&](float px, float py, Ray* ray, RayDifferential* diff) { camera.generate(px, py, ray, diff); };
  engine.beginFrame(scene, context);
  ShadingSettings shading;
  shading.shadowRaysPerLight = 4;
  const Integrator integrator(scene, engine, EffectSet::fromScene(scene), shading);
  FrameImage out;
  ThreadCounters counters;
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      Vec3f sum(0.f);
      for (int s = 0; s < spp; ++s) {
        SampleStream stream(uint32_t(y * width + x), uint32_t(s), 7);
        Ray ray;
        RayDifferential diff;
        camera.generate(x + 0.5f, y + 0.5f, &ray, &diff);
        sum += integrator.radiance(ray, diff, stream, counters);
      }
      out.pixels.push_back(sum / float(spp));
    }
  out.stats.counters = counters;
  engine.endFrame(&out.stats.engine);
  return out;
}

double meanLuminance(const std::vector<Vec3f>& pixels) {
  double sum = 0;
  for (Vec3f p : pixels) sum += (p.x + p.y + p.z) / 3;
  return sum / double(pixels.size());
}

}  // namespace

// The paper's Figure 9 in miniature: the wall behind the camera only shadows the foreground, so
// adaptive LOD reaches it with shadow rays at coarse levels, while uniform LOD tessellates it
// at the level the nearest visible geometry needs. Same picture, far fewer micropolygons.
TEST(FrameEngines, AdaptiveLodMakesFarFewerMicropolygonsThanUniformForTheSameImage) {
  GeneratorOptions options;
  Scene scene = generateScene("shadow_wall", options);
  scene.animate(0);
  auto adaptive = makeMultiresFrameEngine(true);
  auto uniform = makeMultiresFrameEngine(false);
  const FrameImage a = renderWith(*adaptive, scene, 48, 48, 4);
  const FrameImage u = renderWith(*uniform, scene, 48, 48, 4);
  EXPECT_EQ(a.stats.engine.uniformLevel, -1);
  EXPECT_GT(u.stats.engine.uniformLevel, 3);
  EXPECT_GT(a.stats.engine.micropolygons, 0u);
  EXPECT_GT(u.stats.engine.micropolygons, 5 * a.stats.engine.micropolygons)
      << "adaptive " << a.stats.engine.micropolygons << " uniform " << u.stats.engine.micropolygons;
  // Memory less than the micropolygons: at 48 x 48 what both modes build per patch (hierarchy,
  // patch slots, the base kD-tree; the adaptive mode's multi-scale tree too) is most of the
  // adaptive frame's (measured: 10.2 MB against 3.45 MB, micropolygons 16.6x).
  EXPECT_GT(u.stats.engine.builtMemoryBytes, 2.5 * double(a.stats.engine.builtMemoryBytes));
  // Adaptive LOD used several levels (shadow rays coarser than camera rays), uniform one.
  int adaptiveLevels = 0, uniformLevels = 0;
  for (uint64_t n : a.stats.engine.latticesPerLevel) adaptiveLevels += n > 0;
  for (uint64_t n : u.stats.engine.latticesPerLevel) uniformLevels += n > 0;
  EXPECT_GE(adaptiveLevels, 3);
  EXPECT_LE(uniformLevels, 2);  // the fixed level (and level 0, where the probes look)
  // The same picture: equal sample streams, so the difference is geometry only.
  const double la = meanLuminance(a.pixels), lu = meanLuminance(u.pixels);
  EXPECT_GT(la, 0.01);
  EXPECT_NEAR(la, lu, 0.03 * lu);
}

TEST(FrameEngines, EveryEngineSeesTheSceneTheEagerEngineSees) {
  GeneratorOptions options;
  Scene scene = generateScene("courtyard", options);
  scene.animate(0);
  auto eager = makeUniformGridFrameEngine();
  const FrameImage reference = renderWith(*eager, scene, 32, 32);
  for (bool adaptive : {true, false}) {
    auto engine = makeMultiresFrameEngine(adaptive);
    const FrameImage image = renderWith(*engine, scene, 32, 32);
    int differing = 0;
    for (size_t i = 0; i < image.pixels.size(); ++i) {
      const Vec3f d = image.pixels[i] - reference.pixels[i];
      if (std::abs(d.x) + std::abs(d.y) + std::abs(d.z) > 0.1f * (1 + maxComponent(reference.pixels[i]))) ++differing;
    }
    // Tessellations differ (per ray against per patch), so silhouettes and noise may move a
    // little; the scene itself must not.
    EXPECT_LT(differing, int(image.pixels.size() / 10)) << (adaptive ? "adaptive" : "uniform");
    EXPECT_EQ(image.stats.counters.rays[size_t(RayType::Camera)], 32u * 32u);
    EXPECT_EQ(image.stats.engine.basePatches, reference.stats.engine.basePatches);
  }
}

}  // namespace razor
