#include "razor/scene/generators/scenes.h"

#include "razor/scene/generators/cage_builder.h"

namespace razor::generators {

namespace shadow_wall {

constexpr float kWallLength = 40, kWallHeight = 8, kWallThickness = 0.6f, kWallZ = 20;
enum CellTag { kStone, kJoint, kOtherJoint, kFrame };

// The wall, facing -z (towards the foreground) with its base on the ground: a frame round a
// relief of stones in courses separated by recessed mortar joints. Along x the lattice repeats
// (joint, stone, joint, stone); each course recesses one of the two joints of every unit (a
// random half bond), so stones are two lattice units long.
Mesh stoneWall(int size, int material, Random& rng) {
  const float detail = std::sqrt(float(size));
  const int units = int(std::lround(25 * detail)), courses = int(std::lround(10 * detail));
  const float frame = 0.3f, mortar = 0.04f;
  const float unit = (kWallLength - 2 * frame) / units;
  const float course = (kWallHeight - 2 * frame - mortar) / courses;
  LatticeAxis x(-kWallLength / 2);
  x.add(frame, 1, kFrame);
  for (int u = 0; u < units; ++u)
    x.add(mortar, 1, u % 2 ? kOtherJoint : kJoint).add(unit - mortar, 2, kStone);
  x.add(frame, 1, kFrame);
  LatticeAxis y(-0.2f);
  y.add(frame + 0.2f, 1, kFrame);
  std::vector<int> bond;  // per y cell: which joint tag is recessed in that course's stone row
  bond.push_back(-1);
  for (int c = 0; c < courses; ++c) {
    y.add(mortar, 1, kJoint);
    bond.push_back(-1);
    y.add(course - mortar, 1, kStone);
    bond.push_back(rng.coin() ? kJoint : kOtherJoint);
  }
  y.add(mortar, 1, kJoint).add(frame, 1, kFrame);
  bond.push_back(-1);
  bond.push_back(-1);
  LatticeBox box;
  box.axes = {x, y, uniformAxis(kWallZ - kWallThickness / 2, kWallZ + kWallThickness / 2, 1)};
  box.recessDepth[kMinusZ] = 0.06f;
  box.recessed = [&box, bond](int face, const std::array<int, 3>& c) {
    if (face != kMinusZ) return false;
    const int xt = box.axes[0].tag(c[0]), yt = box.axes[1].tag(c[1]);
    if (xt == kFrame || yt == kFrame) return false;
    return yt == kJoint || xt == bond[c[1]];
  };
  return buildLatticeBox(box, "shadow_wall/wall", SubdivisionScheme::Bilinear, material);
}

Scene generate(const GeneratorOptions& options) {
  Scene scene;
  setCommon(scene, "shadow_wall");
  Random rng(options.seed);
  const int sandstone = scene.addMaterial(diffuse("sandstone", {0.6f, 0.5f, 0.38f}));
  const int grass = scene.addMaterial(diffuse("ground", {0.45f, 0.45f, 0.4f}));
  const int red = scene.addMaterial(diffuse("red", {0.6f, 0.15f, 0.1f}));
  const int white = scene.addMaterial(diffuse("white", {0.7f, 0.7f, 0.7f}));
  const int lacquer = scene.addMaterial(schlick("blue_lacquer", {0.1f, 0.2f, 0.5f}, 0.05f, 0.1f));

  const int ground = scene.addMesh(buildPlane(30, 30, 30, 30, false, "shadow_wall/ground", grass));
  const int wall = scene.addMesh(stoneWall(options.size, sandstone, rng));
  const std::array<int, 3> boxMaterials{red, white, lacquer};
  std::vector<int> boxes;
  for (int i = 0; i < 3; ++i)
    boxes.push_back(scene.addMesh(buildBox({-0.5f, 0, -0.5f}, {0.5f, 1, 0.5f}, {2, 2, 2},
                                           fmt::format("shadow_wall/box_{}", i), SubdivisionScheme::Bilinear,
                                           boxMaterials[i])));
  Tube t;
  t.sides = 12, t.segments = 6, t.bottom = -0.05f, t.height = 2.4f, t.radiusBottom = 0.3f,
  t.radiusTop = 0.25f;
  const int column = scene.addMesh(buildTube(t, "shadow_wall/column", SubdivisionScheme::Bilinear, white));

  scene.addNode(Scene::kRoot, "ground", {}, ground);
  const int wallGroup = scene.addNode(Scene::kRoot, "wall_group");
  scene.addNode(wallGroup, "wall", {}, wall);
  const int foreground = scene.addNode(Scene::kRoot, "foreground");
  auto sway = [&](int node, Vec3f at, float yaw) {
    const Vec3f drift{rng.uniform(-0.3f, 0.3f), 0, rng.uniform(-0.3f, 0.3f)};
    const float turn = rng.uniform(-12, 12);
    animateNode(scene, node,
                {keyframe(0, at, yaw), keyframe(kFrameCount / 2.f, at + drift, yaw + turn),
                 keyframe(kFrameCount, at, yaw)});
  };
  const Vec3f boxSizes[] = {{1.2f, 1.2f, 1.2f}, {0.8f, 1.8f, 0.8f}, {1.6f, 0.7f, 1.0f}};
  for (int i = 0; i < 3; ++i) {
    const Vec3f at{-2.6f + 2.6f * i + rng.uniform(-0.4f, 0.4f), 0, rng.uniform(-2.5f, 1.5f)};
    const int node = scene.addNode(foreground, fmt::format("box_{}", i));
    sway(node, at, rng.uniform(0, 90));
    scene.addNode(node, "shape", Transform::scale(boxSizes[i]), boxes[i]);
  }
  for (int i = 0; i < 2; ++i) {
    const int node = scene.addNode(foreground, fmt::format("column_{}", i), {}, column);
    sway(node, {-1.3f + 2.6f * i + rng.uniform(-0.3f, 0.3f), 0, -3.5f + rng.uniform(-0.5f, 0.5f)}, 0);
  }

  // The light, behind and above the wall, faces the foreground. Seen from the ground at z, the
  // wall's top (8 m at z = 19.7) hides the light (y = 13..20.3 at z = 41) below
  // 8 (41 - z) / (19.7 - z): about 80% of it at z = 4 (the bottom of the image), 50% at the
  // foreground's centre, 30% at z = -4 and none beyond z = -15: a penumbra across the view.
  const Vec3f lightCentre{0, 16.6f, 41};
  const Vec3f toForeground = normalize(Vec3f{0, 0.5f, 0} - lightCentre);
  scene.quadLights.push_back(
      calibratedQuadLight(lightCentre, toForeground, 24, 7.9f, {1, 0.95f, 0.88f}, 5.0f, {0, 0.5f, 0}));
  // A weak fill from the camera's side, so the umbra is not black.
  scene.quadLights.push_back(calibratedQuadLight({0, 12, -12}, normalize(Vec3f{0, -12, 12}), 4, 4,
                                                 {0.75f, 0.85f, 1}, 0.5f, {0, 0, 0}, {0, 1, 0}));
  scene.cameraKeys = {cameraKey(0, {0, 2.2f, 9}, {0, 0.8f, -1}, 40)};
  scene.settings.background = {0.3f, 0.35f, 0.45f};
  finish(scene);
  return scene;
}

}  // namespace shadow_wall

}  // namespace razor::generators
