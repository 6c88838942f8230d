#include "razor/render/geometric_error.h"

#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "razor/core/error.h"
#include "razor/render/renderer.h"
#include "razor/scene/generators/cage_builder.h"

namespace razor {

namespace {

// A Lambertian plane under a quad light, seen from above at an angle: flat, so every level of
// detail is the same surface.
Scene litPlane() {
  Scene scene;
  Material m;
  m.albedo = Vec3f(0.5f);
  scene.addMaterial(m);
  Mesh plane;
  plane.name = "plane";
  plane.restPositions = {{-4, -4, 0}, {4, -4, 0}, {4, 4, 0}, {-4, 4, 0}};
  plane.faceVertexCounts = {4};
  plane.faceVertexIndices = {0, 1, 2, 3};
  scene.addNode(Scene::kRoot, "plane", {}, scene.addMesh(plane));
  scene.quadLights.push_back({{-0.5f, -0.5f, 2}, {0, 1, 0}, {1, 0, 0}, Vec3f(10.f)});
  scene.camera.eye = {0, -3, 3};
  scene.camera.target = {0, 0, 0};
  scene.camera.up = {0, 0, 1};
  scene.camera.fovYDegrees = 40;
  scene.film = {32, 32, 2};
  scene.updateWorld();
  return scene;
}

FrameStats measured(Scene& scene, float micropolygonPixels) {
  RenderOptions options;
  options.threads = 2;
  options.width = options.height = 48;
  options.samplesPerPixel = 2;
  options.micropolygonPixels = micropolygonPixels;
  options.geometricErrorProbes = 24;
  options.geometricErrorSamples = 8;
  Renderer renderer(scene, options);
  return renderer.render(0).stats;
}

}  // namespace

// A flat surface has no geometric error at any level: the two shadings of each sample see the
// same plane, so the image-terms estimate is 0 up to float rounding (unbiased, so it may dip
// just below).
TEST(GeometricError, AFlatSurfaceHasNoneInTheImagesTerms) {
  Scene scene = litPlane();
  for (float mp : {16.f, 1.f}) {
    const FrameStats stats = measured(scene, mp);
    EXPECT_EQ(stats.geometricErrorRadianceProbes, 24u * 24);
    EXPECT_EQ(stats.geometricErrorRadianceSamples, 8);
    EXPECT_LT(std::abs(stats.geometricErrorRelMse), 1e-8) << "micropolygons of " << mp << " px";
  }
}

// A Catmull-Clark cube (its limit surface a rounded blob) under a quad light, filling the view.
Scene litBlob() {
  Scene scene = litPlane();
  Material m;
  m.albedo = Vec3f(0.6f, 0.4f, 0.3f);
  const int material = scene.addMaterial(m);
  scene.addNode(Scene::kRoot, "blob", {}, scene.addMesh(generators::buildBox(Vec3f(-1, -1, 0.2f), Vec3f(1, 1, 2.2f), {1, 1, 1}, "blob",
                                                                 SubdivisionScheme::CatmullClark, material)));
  scene.quadLights[0].corner.z = 4;
  scene.updateWorld();
  return scene;
}

// The coarser the micropolygons, the farther the frame's surface from the reference, in
// pixels and in the image: 32-pixel micropolygons keep the cage's facets (normals and the
// silhouette off by far), 1-pixel ones are close to the limit surface.
TEST(GeometricError, CoarserMicropolygonsGiveALargerErrorInTheImagesTerms) {
  Scene scene = litBlob();
  const FrameStats coarse = measured(scene, 32), fine = measured(scene, 1);
  EXPECT_GT(coarse.geometricErrorMeanPixels, fine.geometricErrorMeanPixels);
  EXPECT_GT(coarse.geometricErrorRelMse, 4 * std::max(fine.geometricErrorRelMse, 1e-6));
  EXPECT_GT(coarse.geometricErrorRelMse, 1e-3);
  EXPECT_GT(coarse.geometricErrorMse, 0);
}

TEST(GeometricError, TooFewSamplesPerProbeAreRefusedNamingTheOption) {
  Scene scene = litPlane();
  RenderOptions options;
  options.geometricErrorProbes = 8;
  options.geometricErrorSamples = 1;
  try {
    Renderer renderer(scene, options);
    ADD_FAILURE() << "1 sample per probe was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("--geometric-error-samples"), std::string::npos) << e.what();
  }
}

}  // namespace razor
