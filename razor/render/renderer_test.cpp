#include "razor/render/renderer.h"

#include "razor/core/error.h"
#include "razor/scene/generators.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <utility>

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

// A Lambertian quad (albedo rho, side 4, in object z = 0 facing +z) placed by `place` on a
// node, or the same quad with its corners already in world space (placeInWorld: the node is the
// identity), lit by a point light of intensity I; the camera looks at the quad's centre along
// its world normal through a narrow field, so the image is the radiance near that one point.
struct PlacedPlane {
  Scene scene;
  Vec3f centre, normal, light;
};

PlacedPlane placedPlane(const Transform& place, bool placeInWorld, SubdivisionScheme scheme, float rho, float I) {
  PlacedPlane p;
  Scene& scene = p.scene;
  Material m;
  m.albedo = Vec3f(rho);
  scene.addMaterial(m);
  std::array<Vec3f, 4> corners{{{-2, -2, 0}, {2, -2, 0}, {2, 2, 0}, {-2, 2, 0}}};
  if (placeInWorld)
    for (Vec3f& c : corners) c = place.point(c);
  Mesh mesh = quadMesh("plane", corners);
  mesh.scheme = scheme;
  scene.addNode(Scene::kRoot, "plane", placeInWorld ? Transform() : place, scene.addMesh(mesh));
  // The world normal from the placed corners' winding, not from Transform::normal.
  const Vec3f origin = place.point({-2, -2, 0});
  p.centre = place.point({0, 0, 0});
  p.normal = normalize(cross(place.point({2, -2, 0}) - origin, place.point({-2, 2, 0}) - origin));
  // The light off to one side: a normal turned the wrong way by the rotation sees it at another
  // angle (or not at all).
  Vec3f side, up;
  coordinateSystem(p.normal, &side, &up);
  p.light = p.centre + p.normal * 1.5f + side * 1.2f + up * 0.4f;
  scene.pointLights.push_back({p.light, Vec3f(I)});
  scene.camera.eye = p.centre + p.normal * 3.f;
  scene.camera.target = p.centre;
  scene.camera.up = std::abs(p.normal.y) < 0.9f ? Vec3f(0, 1, 0) : Vec3f(1, 0, 0);
  scene.camera.fovYDegrees = 1;  // +-0.026 around the centre
  scene.film = {16, 16, 4};
  scene.updateWorld();
  return p;
}

// Lambert under a point light: rho / pi * I * cos / r^2 at the centre.
double pointLitRadiance(const PlacedPlane& p, double rho, double I) {
  const Vec3f toLight = p.light - p.centre;
  const double r2 = dot(toLight, toLight);
  return rho / kPi * I * std::max(0.f, dot(p.normal, normalize(toLight))) / r2;
}

// Issue 14: Transform::normal turned rotated normals the wrong way (adj(A) n instead of the
// cofactor matrix times n): a wall rotated 40 degrees about y rendered black. A plane under a
// node rotation, about y and about a skewed axis, with a shear and a mirror, renders the
// closed form and the image of the same plane given in world coordinates, for both schemes.
TEST(AnalyticRender, APlaneUnderANodeTransformMatchesTheClosedFormAndWorldCoordinates) {
  Transform shear;
  shear.m[0][1] = 0.6f;
  shear.m[1][2] = -0.3f;
  const std::pair<const char*, Transform> places[] = {
      {"rotate 40 about y", Transform::translate({0.5f, 1, -2}) * Transform::rotate(40, {0, 1, 0})},
      {"rotate 65 about (1,2,-0.5)", Transform::translate({-1, 0.3f, 0.7f}) * Transform::rotate(65, {1, 2, -0.5f})},
      {"rotate * shear * scale", Transform::rotate(-50, {0.3f, 1, 0.2f}) * shear * Transform::scale({1.5f, 0.7f, 2})},
      {"mirror * rotate", Transform::scale({-1, 1, 1}) * Transform::rotate(30, {1, 0, 1})},
  };
  const float rho = 0.6f, I = 5;
  for (const auto& [name, place] : places)
    for (SubdivisionScheme scheme : {SubdivisionScheme::Bilinear, SubdivisionScheme::CatmullClark}) {
      SCOPED_TRACE(testing::Message() << name << ", " << schemeName(scheme));
      RenderOptions options;
      options.threads = 2;
      PlacedPlane node = placedPlane(place, false, scheme, rho, I);
      PlacedPlane world = placedPlane(place, true, scheme, rho, I);
      const double expected = pointLitRadiance(node, rho, I);
      ASSERT_GT(expected, 0.05);
      const float rendered = Renderer(node.scene, options).render(0).image.mean().x;
      const float reference = Renderer(world.scene, options).render(0).image.mean().x;
      // Across the +-0.026 window cos / r^2 varies linearly to well under 0.1%.
      EXPECT_NEAR(rendered, expected, 2e-3 * expected);
      EXPECT_NEAR(reference, expected, 2e-3 * expected);
      EXPECT_NEAR(rendered, reference, 1e-3 * expected);
      std::printf("[ radiometry ] %s %s: node transform %.6f, world coordinates %.6f, closed form %.6f\n", name,
                  schemeName(scheme), rendered, reference, expected);
    }
}

// Issue 14: lights that emit nothing still cast all their shadow rays.
TEST(Effects, LightsThatEmitNothingCastNoRaysAndAreNoEffect) {
  RenderOptions options;
  options.threads = 1;
  options.samplesPerPixel = 1;
  Scene dark = planeUnderLight(0.5f, 0, 1, 1);  // radiance 0
  dark.pointLights.push_back({{0, 0, 2}, Vec3f(0.f)});
  EXPECT_FALSE(EffectSet::fromScene(dark).softShadows);
  EXPECT_FALSE(EffectSet::fromScene(dark).hardShadows);
  FrameResult r = Renderer(dark, options).render(0);
  EXPECT_EQ(r.stats.counters.rays[size_t(RayType::AreaShadow)], 0u);
  EXPECT_EQ(r.stats.counters.rays[size_t(RayType::PointShadow)], 0u);
  EXPECT_EQ(r.image.mean().x, 0.f);
  // A quad of zero area (parallel edges) beside a real light: only the real one's rays.
  Scene mixed = planeUnderLight(0.5f, 10, 1, 1);
  const FrameResult alone = Renderer(mixed, options).render(0);
  mixed.quadLights.push_back({{0, 0, 1}, {1, 0, 0}, {2, 0, 0}, Vec3f(10.f)});
  ASSERT_EQ(mixed.quadLights.back().area(), 0.f);
  const FrameResult both = Renderer(mixed, options).render(0);
  EXPECT_EQ(both.stats.counters.rays[size_t(RayType::AreaShadow)], 32u * 32 * 64);
  EXPECT_EQ(both.stats.counters.rays[size_t(RayType::AreaShadow)], alone.stats.counters.rays[size_t(RayType::AreaShadow)]);
  EXPECT_EQ(both.image.mean().x, alone.image.mean().x);
}

// Issue 14: a material no mesh uses turned its effect on.
TEST(Effects, MaterialsNoInstancedMeshUsesTurnNothingOn) {
  Scene scene = planeUnderLight(0.5f, 10, 1, 1);
  Material mirror, glossy, displaced;
  mirror.type = MaterialType::Mirror;
  glossy.type = MaterialType::Schlick;
  displaced.displacement = {Displacement::Kind::Waves, 0.1f, 2, ""};
  scene.addMaterial(mirror);
  const int glossyId = scene.addMaterial(glossy);
  scene.addMaterial(displaced);
  EffectSet e = EffectSet::fromScene(scene);
  EXPECT_FALSE(e.mirror);
  EXPECT_FALSE(e.glossy);
  EXPECT_FALSE(e.displacement);
  // A mesh uses the glossy material, but no node instances the mesh: still nothing.
  Mesh unplaced = quadMesh("unplaced", {{{-1, -1, 0.2f}, {1, -1, 0.2f}, {1, 1, 0.2f}, {-1, 1, 0.2f}}});
  unplaced.material = glossyId;
  const int mesh = scene.addMesh(unplaced);
  EXPECT_FALSE(EffectSet::fromScene(scene).glossy);
  scene.addNode(Scene::kRoot, "placed", {}, mesh);
  e = EffectSet::fromScene(scene);
  EXPECT_TRUE(e.glossy);
  EXPECT_FALSE(e.mirror);
  EXPECT_EQ(e.describe(), "soft_shadows glossy");
}

// Issue 14: with glossy off, the Schlick diffuse kept its (1 - F). Glossy off means the
// material is its diffuse base alone: the image of the plain Lambertian material, bit for bit.
TEST(Effects, GlossyOffLeavesThePlainLambertTerm) {
  auto render = [](MaterialType type, bool glossy) {
    Scene scene = planeUnderLight(0.5f, 10, 1, 1);
    scene.materials[0].type = type;
    scene.materials[0].reflectance = Vec3f(0.3f);  // Schlick's R0
    scene.settings.effects = {{"glossy", glossy}};
    RenderOptions options;
    options.threads = 1;
    options.samplesPerPixel = 1;
    return Renderer(scene, options).render(0);
  };
  const FrameResult lambert = render(MaterialType::Diffuse, true);
  const FrameResult off = render(MaterialType::Schlick, false);
  const FrameResult on = render(MaterialType::Schlick, true);
  ASSERT_EQ(off.image.pixels.size(), lambert.image.pixels.size());
  EXPECT_EQ(std::memcmp(off.image.pixels.data(), lambert.image.pixels.data(), off.image.pixels.size() * sizeof(Vec3f)), 0);
  EXPECT_EQ(off.stats.counters.rays[size_t(RayType::Reflection)], 0u);
  // On, the coat takes (1 - F) >= 0.7 of the diffuse and reflects the black background.
  EXPECT_GT(on.stats.counters.rays[size_t(RayType::Reflection)], 0u);
  EXPECT_LT(on.image.mean().x, 0.71f * lambert.image.mean().x);
  EXPECT_GT(on.image.mean().x, 0.5f * lambert.image.mean().x);
}

// Issue 14: --ao-rays 0 was floored to one ray. An explicit 0 casts none and switches the
// effect off (--shadow-rays 0: soft shadows); the scene file's 0 still means "the preset".
TEST(Effects, ZeroRayCountsCastNoRays) {
  Scene scene = planeUnderLight(0.5f, 10, 1, 1);
  scene.settings.background = Vec3f(0.2f);  // a sky: ambient occlusion on
  scene.settings.shadowRays = 0;
  RenderOptions options;
  options.threads = 1;
  options.samplesPerPixel = 1;
  options.quality = "fast";
  auto rays = [](const FrameResult& r, RayType t) { return r.stats.counters.rays[size_t(t)]; };
  const FrameResult preset = Renderer(scene, options).render(0);
  EXPECT_EQ(rays(preset, RayType::AmbientOcclusion), 32u * 32 * 2);  // fast: 2 AO rays
  EXPECT_EQ(rays(preset, RayType::AreaShadow), 32u * 32 * 1);
  options.aoRays = 0;
  Renderer noAo(scene, options);
  EXPECT_FALSE(noAo.settings().effects.ambientOcclusion);
  const FrameResult a = noAo.render(0);
  EXPECT_EQ(rays(a, RayType::AmbientOcclusion), 0u);
  EXPECT_EQ(rays(a, RayType::AreaShadow), 32u * 32);
  options.shadowRays = 0;
  Renderer none(scene, options);
  EXPECT_FALSE(none.settings().effects.softShadows);
  const FrameResult b = none.render(0);
  EXPECT_EQ(rays(b, RayType::AreaShadow), 0u);
  EXPECT_EQ(b.image.mean().x, 0.f);
  options.aoRays = -1;
  EXPECT_THROW(Renderer(scene, options), Error);
  options.aoRays = 4097;
  EXPECT_THROW(Renderer(scene, options), Error);
}

// Issue 14: a 32768 x 32768 film ended in std::bad_alloc. It is refused before anything is
// allocated, naming where the size came from and the limit.
TEST(Renderer, AFilmOverTheLimitIsRefusedBeforeAllocating) {
  Scene scene = planeUnderLight(0.5f, 10, 1, 1);
  RenderOptions options;
  options.width = options.height = 32768;
  try {
    Renderer renderer(scene, options);
    ADD_FAILURE() << "a 32768 x 32768 film was accepted";
  } catch (const Error& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("--width/--height: film 32768x32768 has 1073741824 pixels, over the limit of 268435456"),
              std::string::npos) << message;
  }
  // The memory check, with the memory available given.
  EXPECT_NO_THROW(checkFilmSize(1000, 1000, 3, "f", 36'000'000));
  EXPECT_THROW(checkFilmSize(1000, 1000, 3, "f", 35'999'999), Error);
  EXPECT_EQ(filmBytes(16384, 16384, 3), 16384ull * 16384 * 36);
  options.width = options.height = 64;
  EXPECT_NO_THROW(Renderer(scene, options));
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
  EXPECT_EQ(single.stats.engine.packets, 0u);
  EXPECT_GT(packets.stats.engine.packets, 40u * 40u * 2u / 8u);  // camera packets, then shadow and AO packets
  options.packetWidth = 3;
  EXPECT_THROW(Renderer(scene, options), razor::Error);
}

}  // namespace razor

namespace razor {

// Issue 18: the sampling error estimated from the two halves of each pixel's samples
// (render/error_estimate.h), against errors known without it.
namespace {

// A frame of `scene` with the given samples per pixel and sample seed, 2 threads.
FrameResult renderWith(Scene& scene, int spp, uint64_t seed, RenderOptions options = {}) {
  options.threads = 2;
  options.samplesPerPixel = spp;
  options.seed = seed;
  Renderer renderer(scene, options);
  return renderer.render(0);
}

Image constantImage(int width, int height, float value) {
  Image image(width, height);
  for (Vec3f& p : image.pixels) p = Vec3f(value);
  return image;
}

}  // namespace

// The plane under a quad light is known in closed form (within 1% over the view, so its
// squared bias is under 1e-4 of the value squared, 1% of the error measured here): one shadow
// ray per sample makes the noise, 8 samples per pixel (halves: a checkerboard of the 2 x 4
// strata, which see the same light). Over 64 x 64 gray pixels both the estimate and the
// measurement have a relative standard deviation of about 2-3%; M in the reference's place
// adds about 3 Var(M) / M^2 (2%) to the estimated relmse: within 20% is over 4 deviations.
TEST(SamplingError, TheEstimateMatchesTheErrorOfAPlaneUnderALightAgainstItsClosedForm) {
  Scene scene = planeUnderLight(0.5f, 10, 1, 1);
  RenderOptions options;
  options.width = options.height = 64;
  options.shadowRays = 1;
  const FrameResult result = renderWith(scene, 8, 5, options);
  const SamplingErrorEstimate& estimate = result.stats.samplingError;
  ASSERT_TRUE(estimate.available());
  EXPECT_EQ(estimate.samples[0], 4);
  EXPECT_EQ(estimate.samples[1], 4);
  const float expected = float(0.5 / kPi * rectangleIrradiance(10, 1, 1, 1));
  const ImageError measured = measureImageError(result.image, constantImage(64, 64, expected));
  EXPECT_GT(measured.relmse, 1e-3);  // noise to measure
  EXPECT_NEAR(estimate.error.mse / measured.mse, 1.0, 0.2) << estimate.error.mse << " " << measured.mse;
  EXPECT_NEAR(estimate.error.relmse / measured.relmse, 1.0, 0.2) << estimate.error.relmse << " " << measured.relmse;
}

// A generated scene against its converged reference (256 samples per pixel, another sample
// seed; its own noise adds 1.6% to the measured error at 4 samples): edges, shadows and ambient
// occlusion, halves that take different strata of each pixel. Within the factor 1.5.
TEST(SamplingError, TheEstimateIsWithinAFactorOf1_5OfTheErrorAgainstAConvergedReference) {
  for (const char* name : {"courtyard", "shadow_wall"}) {
    SCOPED_TRACE(name);
    Scene scene = generateScene(name, {1, 1});
    RenderOptions options;
    options.width = options.height = 32;
    options.quality = "fast";
    const Image reference = renderWith(scene, 256, 99, options).image;
    const FrameResult result = renderWith(scene, 4, 1, options);
    const ImageError measured = measureImageError(result.image, reference);
    const ImageError& estimated = result.stats.samplingError.error;
    EXPECT_GT(measured.relmse, 1e-3);
    EXPECT_LT(estimated.relmse / measured.relmse, 1.5) << estimated.relmse << " " << measured.relmse;
    EXPECT_GT(estimated.relmse / measured.relmse, 1 / 1.5) << estimated.relmse << " " << measured.relmse;
    EXPECT_NEAR(estimated.relativeRmse / measured.relativeRmse, 1.0, 0.25);
  }
}

// The halves are the film's samples split in two: together they are the image, and every
// sample of a stratified set goes to one of them.
TEST(SamplingError, TheHalvesTogetherAreTheImage) {
  Scene scene = generateScene("courtyard", {1, 1});
  RenderOptions options;
  options.width = options.height = 16;
  options.quality = "fast";
  options.keepHalves = true;
  for (int spp : {2, 5, 9}) {
    const FrameResult result = renderWith(scene, spp, 3, options);
    const int a = result.stats.samplingError.samples[0], b = result.stats.samplingError.samples[1];
    EXPECT_EQ(a + b, spp);
    EXPECT_LE(std::abs(a - b), 1);
    EXPECT_FALSE(result.stats.halvesWholeSets);
    for (size_t i = 0; i < result.image.pixels.size(); ++i)
      for (int c = 0; c < 3; ++c)
        EXPECT_NEAR((a * result.halves[0].pixels[i][c] + b * result.halves[1].pixels[i][c]) / spp,
                    result.image.pixels[i][c], 1e-5f * (1 + result.image.pixels[i][c]));
  }
  options.samplesPerPixel = 1;  // one sample per pixel: no second half to write
  EXPECT_THROW(Renderer(scene, options), Error);
}

// render --target-error: passes, half of each to each half, until the estimate is at the target,
// which the error against the closed form then meets within the factor 1.5.
TEST(ProgressiveRender, StopsWhenTheEstimateReachesTheTargetAndTheMeasuredErrorIsThere) {
  Scene scene = planeUnderLight(0.5f, 10, 1, 1);
  const float expected = float(0.5 / kPi * rectangleIrradiance(10, 1, 1, 1));
  for (double target : {3e-3, 3e-4}) {
    SCOPED_TRACE(target);
    RenderOptions options;
    options.width = options.height = 32;
    options.shadowRays = 1;
    options.targetError = target;
    int calls = 0;
    options.onPass = [&calls](const FrameStats&) { ++calls; };
    const FrameResult result = renderWith(scene, 2, 11, options);
    const FrameStats& stats = result.stats;
    EXPECT_TRUE(stats.targetReached);
    ASSERT_FALSE(stats.passes.empty());
    EXPECT_EQ(calls, int(stats.passes.size()));
    EXPECT_EQ(stats.passes.back().samplesPerPixel, stats.samplesPerPixel);
    EXPECT_EQ(stats.samplesPerPixel % 2, 0);  // passes of as many samples in each half
    EXPECT_TRUE(stats.halvesWholeSets);
    EXPECT_EQ(stats.samplingError.samples[0], stats.samplingError.samples[1]);
    EXPECT_LE(stats.samplingError.error.relmse, target);
    for (size_t p = 1; p < stats.passes.size(); ++p)
      EXPECT_GT(stats.passes[p].samplesPerPixel, stats.passes[p - 1].samplesPerPixel);
    for (const FrameStats::Pass& p : stats.passes) EXPECT_EQ(p.rays.shadow, 1);  // given: not the plan's to change
    const double measured = measureImageError(result.image, constantImage(32, 32, expected)).relmse;
    EXPECT_LT(measured, 1.5 * target);
    EXPECT_GT(measured, target / 1.5);
  }
}

// With the shadow rays free the plan starts at one ray, probes twice it, then chooses from its
// model. Every pass records the counts it rendered (the shadow rays counted are
// theirs, sample for sample), both halves hold the same mix of passes, and the error of the
// weighted mix against the closed form is what its halves estimate, within the factor
// 1.5 (every count's expectation is the same).
TEST(ProgressiveRender, ChoosesShadowRaysPassByPassAndTheMixedImageStaysUnbiased) {
  Scene scene = planeUnderLight(0.5f, 10, 1, 1);
  scene.settings.shadowRays = 4;
  const float expected = float(0.5 / kPi * rectangleIrradiance(10, 1, 1, 1));
  constexpr double kTarget = 1e-4;
  RenderOptions options;
  options.width = options.height = 32;
  options.targetError = kTarget;
  const FrameResult result = renderWith(scene, 2, 11, options);
  const FrameStats& stats = result.stats;
  EXPECT_TRUE(stats.targetReached);
  ASSERT_GE(stats.passes.size(), 3u);
  EXPECT_EQ(stats.passes[0].rays, (RayCounts{1, 0}));  // one ray (not the scene's 4); AO off (no sky)
  EXPECT_EQ(stats.passes[1].rays, (RayCounts{2, 0}));  // the probe
  // The noise is all the shadow rays' (the irradiance varies by under 1% over the image), so
  // the model never goes back below the probe's count: a camera sample would have to cost under
  // a tenth of a shadow ray for fewer to be cheaper. How many more it takes rests on measured
  // times (8, the most it may, on a quiet machine; the probe's 2 under a loaded ctest).
  for (size_t p = 2; p < stats.passes.size(); ++p) EXPECT_GE(stats.passes[p].rays.shadow, 2) << "pass " << p;
  uint64_t shadowRays = 0;
  int samples = 0;
  for (const FrameStats::Pass& p : stats.passes) {
    samples += p.samples;
    EXPECT_EQ(p.samplesPerPixel, samples);
    EXPECT_EQ(p.samples % 2, 0);
    EXPECT_EQ(p.rays.ao, 0);
    EXPECT_LE(p.rays.shadow, ProgressivePlan::kMaxRays);
    shadowRays += uint64_t(p.samples) * uint64_t(p.rays.shadow) * 32 * 32;
  }
  EXPECT_EQ(stats.counters.rays[size_t(RayType::AreaShadow)], shadowRays);
  EXPECT_EQ(stats.samplingError.samples[0], stats.samplingError.samples[1]);
  EXPECT_LE(stats.samplingError.error.relmse, kTarget);
  const double measured = measureImageError(result.image, constantImage(32, 32, expected)).relmse;
  // The estimate of the weighted mix is the image's error (a pass's last samples may take it
  // well below the target: more rays on a light without occluders gain faster than 1/s).
  const double estimated = stats.samplingError.error.relmse;
  EXPECT_LT(measured, 1.5 * estimated);
  EXPECT_GT(measured, estimated / 1.5);
  EXPECT_LT(measured, 1.5 * kTarget);
}

TEST(ProgressiveRender, BadTargetsAreRefusedNamingTheOption) {
  Scene scene = planeUnderLight(0.5f, 10, 1, 1);
  for (double bad : {-1.0, double(NAN), double(INFINITY)}) {
    RenderOptions options;
    options.targetError = bad;
    try {
      Renderer renderer(scene, options);
      ADD_FAILURE() << "target " << bad << " was accepted";
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("--target-error"), std::string::npos) << e.what();
    }
  }
  RenderOptions options;
  options.targetError = 1e-3;
  options.repeatTrace = true;
  EXPECT_THROW(Renderer(scene, options), Error);
}

}  // namespace razor
