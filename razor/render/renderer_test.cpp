#include "razor/render/renderer.h"

#include "razor/core/error.h"
#include "razor/scene/generators.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstring>

namespace razor {

namespace {

// A mesh of one quad over four corners.
Mesh quadMesh(const std::string& name, std::array<Vec3f, 4> corners) {
  Mesh m;
  m.name = name;
  m.restPositions.assign(corners.begin(), corners.end());
  m.faceVertexCounts = {4};
  m.faceVertexIndices = {0, 1, 2, 3};
  return m;
}

// A Lambertian plane (albedo rho, in z = 0, facing +z) under a square quad light of side `side`
// and radiance L at height h, facing down; the camera looks straight down at the plane.
Scene planeUnderLight(float rho, float L, float side, float h) {
  Scene scene;
  Material m;
  m.albedo = Vec3f(rho);
  scene.addMaterial(m);
  scene.addNode(Scene::kRoot, "plane", {}, scene.addMesh(quadMesh("plane", {{{-20, -20, 0}, {20, -20, 0}, {20, 20, 0}, {-20, 20, 0}}})));
  // Corner and edges ordered so that cross(edge0, edge1) points down (-z), toward the plane.
  const float s = side / 2;
  scene.quadLights.push_back({{-s, -s, h}, {0, side, 0}, {side, 0, 0}, Vec3f(L)});
  scene.camera.eye = {0, 0, 0.5f};
  scene.camera.target = {0, 0, 0};
  scene.camera.up = {0, 1, 0};
  scene.camera.fovYDegrees = 10;  // a small patch of the plane around the point below the light
  scene.film = {32, 32, 16};
  scene.settings.shadowRays = 64;
  scene.updateWorld();
  return scene;
}

// Irradiance at a point below the centre of a parallel a x b rectangle at height h: four times
// the corner form factor (Howell's catalogue, configuration B-3), E = pi * L * F.
double rectangleIrradiance(double L, double a, double b, double h) {
  const double x = a / 2 / h, y = b / 2 / h;
  const double corner = (x / std::sqrt(1 + x * x) * std::atan(y / std::sqrt(1 + x * x)) +
                         y / std::sqrt(1 + y * y) * std::atan(x / std::sqrt(1 + y * y))) /
                        (2 * kPi);
  return kPi * L * 4 * corner;
}

}  // namespace

TEST(AnalyticRender, LambertianPlaneUnderAQuadLightMatchesTheClosedForm) {
  // The radiometric fact of ../shared/notes/anchors.md: albedo 0.5, 1 x 1 light of radiance 10
  // at height 1 gives reflected radiance 0.5 / pi * E = 1.1973 below the centre.
  const double expected = 0.5 / kPi * rectangleIrradiance(10, 1, 1, 1);
  EXPECT_NEAR(expected, 1.1973, 1e-3);
  Scene scene = planeUnderLight(0.5f, 10, 1, 1);
  RenderOptions options;
  options.threads = 2;
  Renderer renderer(scene, options);
  FrameResult result = renderer.render(0);
  // The image spans +-0.044 around the centre, where the irradiance falls by under 1%.
  const Vec3f mean = result.image.mean();
  EXPECT_NEAR(mean.x, expected, 0.012 * expected);
  EXPECT_FLOAT_EQ(mean.x, mean.y);
  EXPECT_EQ(result.stats.counters.rays[size_t(RayType::AreaShadow)], 32u * 32 * 16 * 64);
}

TEST(AnalyticRender, OccluderCastsAFullShadow) {
  Scene scene = planeUnderLight(0.5f, 10, 1, 1);
  // A 4 x 4 blocker between plane and light: every shadow ray from the viewed region is blocked.
  Mesh blocker = quadMesh("blocker", {{{-2, -2, 0.5f}, {2, -2, 0.5f}, {2, 2, 0.5f}, {-2, 2, 0.5f}}});
  scene.camera.eye = {0, 0, 0.25f};  // below the blocker
  scene.addNode(Scene::kRoot, "blocker", {}, scene.addMesh(blocker));
  scene.updateWorld();
  RenderOptions options;
  options.threads = 1;
  options.samplesPerPixel = 1;
  Renderer renderer(scene, options);
  EXPECT_EQ(renderer.render(0).image.mean().x, 0.f);
}

TEST(Determinism, ImagesAreBitIdenticalForEveryThreadCount) {
  Scene scene = planeUnderLight(0.5f, 10, 1, 1);
  // Something to shade and shadow: a tilted quad casting a partial shadow into view.
  Mesh tilted = quadMesh("tilted", {{{-0.02f, -0.3f, 0.3f}, {0.3f, -0.3f, 0.35f}, {0.3f, 0.3f, 0.4f}, {-0.02f, 0.3f, 0.3f}}});
  scene.addNode(Scene::kRoot, "tilted", {}, scene.addMesh(tilted));
  scene.camera.eye = {0, 0, 2};
  scene.camera.fovYDegrees = 30;
  scene.updateWorld();
  Image reference;
  for (int threads : {1, 2, 3, 8}) {
    RenderOptions options;
    options.threads = threads;
    options.samplesPerPixel = 4;
    Renderer renderer(scene, options);
    Image image = renderer.render(0).image;
    if (threads == 1) {
      reference = image;
      continue;
    }
    ASSERT_EQ(image.pixels.size(), reference.pixels.size());
    EXPECT_EQ(std::memcmp(image.pixels.data(), reference.pixels.data(), image.pixels.size() * sizeof(Vec3f)), 0)
        << threads << " threads";
  }
  // The test needs shadow structure: some pixels dark, some lit.
  float lo = 1e9f, hi = 0;
  for (const Vec3f& p : reference.pixels) { lo = std::min(lo, p.x); hi = std::max(hi, p.x); }
  EXPECT_LT(lo, 0.5f * hi);
}

TEST(Effects, ASceneWithoutLightsCastsNoShadowRays) {
  Scene scene = planeUnderLight(0.5f, 10, 1, 1);
  scene.quadLights.clear();
  scene.settings.background = Vec3f(0.f);
  RenderOptions options;
  options.threads = 1;
  options.samplesPerPixel = 1;
  Renderer renderer(scene, options);
  FrameResult r = renderer.render(0);
  EXPECT_EQ(r.stats.counters.rays[size_t(RayType::AreaShadow)], 0u);
  EXPECT_EQ(r.stats.counters.rays[size_t(RayType::PointShadow)], 0u);
  EXPECT_EQ(r.stats.counters.rays[size_t(RayType::Reflection)], 0u);
  EXPECT_EQ(r.stats.counters.rays[size_t(RayType::Camera)], 32u * 32);
}

TEST(Renderer, AnimationRebuildsEachFrameFromTheSceneGraph) {
  Scene scene = planeUnderLight(0.5f, 10, 1, 1);
  Mesh box = quadMesh("mover", {{{-0.3f, -0.3f, 0.2f}, {0.3f, -0.3f, 0.2f}, {0.3f, 0.3f, 0.2f}, {-0.3f, 0.3f, 0.2f}}});
  int node = scene.addNode(Scene::kRoot, "mover", {}, scene.addMesh(box));
  NodeAnimation anim;
  anim.node = node;
  anim.keys = {Keyframe{0, {5, 0, 0}}, Keyframe{1, {0, 0, 0}}};  // out of the light's way, then under it
  scene.nodeAnimations.push_back(anim);
  scene.frameCount = 2;
  scene.camera.eye = {0, 0, 0.1f};
  scene.updateWorld();
  RenderOptions options;
  options.threads = 2;
  options.samplesPerPixel = 1;
  Renderer renderer(scene, options);
  const float lit = renderer.render(0).image.mean().x;
  const float shadowed = renderer.render(1).image.mean().x;
  EXPECT_GT(lit, 1.f);
  EXPECT_EQ(shadowed, 0.f);
}

}  // namespace razor

namespace razor {

TEST(Renderer, ACropWindowRendersExactlyThoseSamplesOfTheWholeFrame) {
  Scene scene = planeUnderLight(0.5f, 10, 1, 1);
  RenderOptions options;
  options.threads = 2;
  options.samplesPerPixel = 2;
  Renderer whole(scene, options);
  const FrameResult full = whole.render(0);
  options.crop = {5, 9, 12, 7};
  Renderer cropped(scene, options);
  const FrameResult part = cropped.render(0);
  ASSERT_EQ(part.image.width, 12);
  ASSERT_EQ(part.image.height, 7);
  for (int y = 0; y < 7; ++y)
    for (int x = 0; x < 12; ++x) {
      const Vec3f a = part.image.at(x, y), b = full.image.at(x + 5, y + 9);
      ASSERT_EQ(std::memcmp(&a, &b, sizeof a), 0) << x << "," << y;
    }
  EXPECT_EQ(part.stats.counters.rays[size_t(RayType::Camera)], 12u * 7u * 2u);
  options.crop = {30, 0, 3, 1};  // past the 32-pixel film
  EXPECT_THROW(Renderer(scene, options), razor::Error);
}

// Camera packets (each sample's camera rays of a 4x4-pixel block through one
// Accelerator::intersectPacket) render the image of single rays bit for bit, with the same rays,
// for every packet width of the engine. Crop windows whose sides are not multiples of 4 leave
// partial blocks at every edge; a lens adds its sample's draws to each camera ray.
TEST(Renderer, CameraPacketsRenderTheImageOfSingleRays) {
  Scene scene = generateScene("courtyard", {1, 1});
  struct Case {
    std::array<int, 4> crop;
    float aperture;
    int packetWidth;
  };
  for (const Case& c : {Case{{0, 0, 0, 0}, 0.f, 8}, Case{{3, 5, 29, 22}, 0.f, 4}, Case{{1, 2, 7, 3}, 0.05f, 16},
                        Case{{3, 5, 29, 22}, 0.f, 1}}) {
    SCOPED_TRACE(testing::Message() << "crop " << c.crop[0] << "," << c.crop[1] << "," << c.crop[2] << ","
                                    << c.crop[3] << " aperture " << c.aperture << " packet width " << c.packetWidth);
    scene.camera.aperture = c.aperture;
    for (CameraKey& key : scene.cameraKeys) key.camera.aperture = c.aperture;  // render(0) poses the camera
    RenderOptions options;
    options.threads = 2;
    options.width = options.height = 40;
    options.samplesPerPixel = 2;
    options.quality = "fast";
    options.crop = c.crop;
    options.packetWidth = c.packetWidth;
    options.cameraPackets = false;
    Renderer single(scene, options);
    const FrameResult a = single.render(0);
    options.cameraPackets = true;
    Renderer packets(scene, options);
    const FrameResult b = packets.render(0);
    ASSERT_TRUE(packets.settings().cameraPackets);
    EXPECT_EQ(packets.settings().effects.depthOfField, c.aperture > 0);
    ASSERT_EQ(a.image.pixels.size(), b.image.pixels.size());
    EXPECT_EQ(std::memcmp(a.image.pixels.data(), b.image.pixels.data(), a.image.pixels.size() * sizeof(Vec3f)), 0);
    const size_t pixels = size_t(packets.settings().cropWidth) * size_t(packets.settings().cropHeight);
    EXPECT_EQ(b.stats.counters.rays[size_t(RayType::Camera)], pixels * 2);
    for (size_t type = 0; type < a.stats.counters.rays.size(); ++type)
      EXPECT_EQ(a.stats.counters.rays[type], b.stats.counters.rays[type]) << "ray type " << type;
    EXPECT_EQ(a.stats.counters.shadedHits, b.stats.counters.shadedHits);
    EXPECT_GT(b.stats.counters.traceCycles, 0u);
  }
  // Every ray alone (the single_ray variant) against packets everywhere (the full variant's
  // camera, shadow and AO packets): the same image.
  scene.camera.aperture = 0;
  for (CameraKey& key : scene.cameraKeys) key.camera.aperture = 0;
  RenderOptions options;
  options.threads = 2;
  options.width = options.height = 40;
  options.samplesPerPixel = 2;
  options.quality = "balanced";
  options.packetWidth = 1;
  options.cameraPackets = false;
  const FrameResult single = Renderer(scene, options).render(0);
  options.packetWidth = 8;
  options.cameraPackets = true;
  const FrameResult packets = Renderer(scene, options).render(0);
  EXPECT_EQ(std::memcmp(single.image.pixels.data(), packets.image.pixels.data(),
                        single.image.pixels.size() * sizeof(Vec3f)), 0);
  EXPECT_EQ(single.stats.packets, 0u);
  EXPECT_GT(packets.stats.packets, 40u * 40u * 2u / 8u);  // camera packets, then shadow and AO packets
  options.packetWidth = 3;
  EXPECT_THROW(Renderer(scene, options), razor::Error);
}

}  // namespace razor
