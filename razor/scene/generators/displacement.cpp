#include "razor/scene/generators/scenes.h"

#include "razor/scene/generators/cage_builder.h"

namespace razor::generators {

namespace displacement {

Scene generate(const GeneratorOptions& options) {
  Scene scene;
  setCommon(scene, "displacement");
  Random rng(options.seed);
  const float detail = std::sqrt(float(options.size));

  Material ground = diffuse("displaced_ground", {0.55f, 0.5f, 0.45f});
  ground.displacement = {Displacement::Kind::Waves, 0.15f, 8, ""};
  Material blob = schlick("displaced_blob", {0.6f, 0.35f, 0.2f}, 0.04f, 0.3f);
  blob.displacement = {Displacement::Kind::Noise, 0.08f, 3, ""};
  Material rock = diffuse("displaced_rock", {0.4f, 0.4f, 0.42f});
  rock.displacement = {Displacement::Kind::Noise, 0.04f, 6, ""};
  const int groundMaterial = scene.addMaterial(ground), blobMaterial = scene.addMaterial(blob),
            rockMaterial = scene.addMaterial(rock);

  const int planeCells = int(std::lround(32 * detail)), cubeCells = int(std::lround(4 * detail));
  const int plane =
      scene.addMesh(buildPlane(8, 8, planeCells, planeCells, true, "displacement/plane", groundMaterial));
  const int cube =
      scene.addMesh(buildBox(Vec3f(-1.f), Vec3f(1.f), {cubeCells, cubeCells, cubeCells}, "displacement/blob",
                             SubdivisionScheme::CatmullClark, blobMaterial));
  const int rockMesh = scene.addMesh(buildBox(Vec3f(-0.5f), Vec3f(0.5f), {2, 2, 2}, "displacement/rock",
                                              SubdivisionScheme::CatmullClark, rockMaterial));

  scene.addNode(Scene::kRoot, "plane", {}, plane);
  Deformation swell;
  swell.kind = Deformation::Kind::Wave;
  swell.mesh = plane;
  swell.axis = {0, 1, 0};
  swell.amplitude = 0.08f;
  swell.wavelength = 6;
  swell.speed = 0.02f;
  scene.deformations.push_back(swell);

  const int spinner = scene.addNode(Scene::kRoot, "blob", {}, cube);
  animateNode(scene, spinner,
              {keyframe(0, {0, 1.5f, 0}, 0, {0.2f, 1, 0.1f}),
               keyframe(kFrameCount, {0, 1.5f, 0}, 360, {0.2f, 1, 0.1f})});
  const int rocks = scene.addNode(Scene::kRoot, "rocks");
  for (int i = 0; i < 4; ++i) {
    const float angle = rng.uniform(0, 2 * kPi), radius = rng.uniform(2.5f, 5);
    const float s = rng.uniform(0.5f, 1.1f);
    scene.addNode(rocks, fmt::format("rock_{}", i),
                  translate(radius * std::cos(angle), 0.2f * s, radius * std::sin(angle)) *
                      rotateY(rng.uniform(0, 360)) * Transform::scale({s, 0.7f * s, s}),
                  rockMesh);
  }

  // Grazing light from -x, 12 degrees above the horizon; long shadows from every ridge.
  const Vec3f toLight = skyDirection(12, -90);
  scene.quadLights.push_back(
      calibratedQuadLight(toLight * 60, -toLight, 12, 4, {1, 0.9f, 0.75f}, 3.6f, {0, 0, 0}));
  scene.quadLights.push_back(
      calibratedQuadLight({0, 20, 0}, {0, -1, 0}, 6, 6, {0.7f, 0.8f, 1}, 0.45f, {0, 0, 0}, {0, 1, 0}));
  scene.cameraKeys = {
      cameraKey(0, {0, 5, 12}, {0, 0.6f, 0}, 45),
      cameraKey(30, {8, 4, 9}, {0, 0.6f, 0}, 45),
      cameraKey(59, {0, 5, 12}, {0, 0.6f, 0}, 45),
  };
  scene.settings.background = {0.25f, 0.3f, 0.4f};
  finish(scene);
  return scene;
}

}  // namespace displacement

}  // namespace razor::generators
