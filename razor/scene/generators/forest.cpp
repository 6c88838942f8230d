#include "razor/scene/generators/scenes.h"

#include "razor/scene/generators/cage_builder.h"

namespace razor::generators {

namespace forest {

constexpr float kSpacing = 7;
constexpr int kTrunkVariants = 3, kBranchVariants = 2, kLeafVariants = 2;

struct Trunk {
  int mesh;
  float height;
  Vec3f swayAxis;
  float swayAmplitude, swaySpeed;
};

struct Shared {
  std::vector<Trunk> trunks;
  std::vector<int> branches;  // meshes, along +y from the origin
  std::vector<float> branchLengths;
  std::vector<int> leafClusters;
};

Mesh leafCluster(int variant, int material, Random& rng) {
  CageBuilder b;
  constexpr int kLeaves = 24;
  for (int i = 0; i < kLeaves; ++i) {
    const Vec3f offset{rng.uniform(-0.7f, 0.7f), rng.uniform(-0.35f, 0.5f), rng.uniform(-0.7f, 0.7f)};
    const Transform place = Transform::translate(offset) * rotateY(rng.uniform(0, 360)) *
                            Transform::rotate(rng.uniform(-35, 35), {1, 0, 0}) *
                            Transform::rotate(rng.uniform(-20, 30), {0, 0, 1});
    addLeaf(b, place, rng.uniform(0.32f, 0.46f), rng.uniform(0.15f, 0.22f), rng.uniform(0.03f, 0.09f));
  }
  return b.finish(fmt::format("forest/leaves_{}", variant), SubdivisionScheme::CatmullClark, material);
}

void addSharedMeshes(Scene& scene, Shared& s, Random& rng) {
  const int bark = scene.addMaterial(diffuse("bark", {0.3f, 0.2f, 0.13f}));
  const int leaf = scene.addMaterial(schlick("leaf", {0.18f, 0.42f, 0.12f}, 0.04f, 0.4f));
  for (int v = 0; v < kTrunkVariants; ++v) {
    Tube t;
    t.sides = 8, t.segments = 6, t.bottom = -0.4f, t.height = 5.9f + 1.0f * v;
    t.radiusBottom = 0.3f, t.radiusTop = 0.1f, t.topCreaseSharpness = 2.0f;
    const int mesh =
        scene.addMesh(buildTube(t, fmt::format("forest/trunk_{}", v), SubdivisionScheme::CatmullClark, bark));
    const float azimuth = rng.uniform(0, 2 * kPi);
    s.trunks.push_back({mesh,
                        t.bottom + t.height,
                        {std::cos(azimuth), 0, std::sin(azimuth)},
                        0.15f,
                        rng.uniform(0.02f, 0.04f)});
  }
  for (int v = 0; v < kBranchVariants; ++v) {
    Tube t;
    t.sides = 6, t.segments = 3, t.bottom = 0, t.height = v == 0 ? 2.4f : 1.6f;
    t.radiusBottom = 0.09f, t.radiusTop = 0.035f;
    s.branches.push_back(scene.addMesh(
        buildTube(t, fmt::format("forest/branch_{}", v), SubdivisionScheme::CatmullClark, bark)));
    s.branchLengths.push_back(t.height);
  }
  for (int v = 0; v < kLeafVariants; ++v) s.leafClusters.push_back(scene.addMesh(leafCluster(v, leaf, rng)));
  for (const Trunk& t : s.trunks) {
    Deformation d;
    d.kind = Deformation::Kind::Bend;
    d.mesh = t.mesh;
    d.axis = t.swayAxis;
    d.amplitude = t.swayAmplitude;
    d.wavelength = t.height;
    d.speed = t.swaySpeed;
    scene.deformations.push_back(d);
  }
}

// A leaf cluster rocking a few degrees about a random axis at `at` in its parent's frame.
void addLeafCluster(Scene& scene, const Shared& s, int parent, Vec3f at, Random& rng) {
  const int node = scene.addNode(parent, "leaves", {}, s.leafClusters[rng.index(int(s.leafClusters.size()))]);
  const Vec3f axis = normalize(Vec3f{rng.uniform(-1, 1), 0.3f, rng.uniform(-1, 1)});
  const float base = rng.uniform(0, 360), rock = rng.uniform(3, 7);
  const int period = 10 + rng.index(10);
  std::vector<Keyframe> keys;
  for (int f = 0, k = 0; f <= kFrameCount; f += period, ++k) {
    // A fixed random turn about the tilted axis, rocking a few degrees either side of it.
    keys.push_back(keyframe(float(f), at, base + (k % 2 ? rock : -rock), axis));
  }
  animateNode(scene, node, std::move(keys));
}

// The crown (branches and their leaves) follows the trunk's Bend at the mean branch height by
// keyframes every 2 frames, so branches stay rooted in the swaying trunk.
void animateCrown(Scene& scene, int crown, const Trunk& trunk, float branchHeight) {
  const float h = branchHeight / trunk.height;
  std::vector<Keyframe> keys;
  for (int f = 0; f <= kFrameCount; f += 2) {
    const float sway = trunk.swayAmplitude * h * h * std::sin(2 * kPi * trunk.swaySpeed * f);
    keys.push_back(keyframe(float(f), trunk.swayAxis * sway));
  }
  animateNode(scene, crown, std::move(keys));
}

void addTree(Scene& scene, const Shared& s, int parent, int index, Vec3f position, Random& rng) {
  const Trunk& trunk = s.trunks[rng.index(int(s.trunks.size()))];
  const float scale = rng.uniform(0.85f, 1.15f);
  const int tree = scene.addNode(
      parent, fmt::format("tree_{}", index),
      Transform::translate(position) * rotateY(rng.uniform(0, 360)) * Transform::scale(Vec3f(scale)));
  scene.addNode(tree, "trunk", {}, trunk.mesh);
  const int crown = scene.addNode(tree, "crown");
  const int branchCount = 5 + rng.index(3);
  float meanHeight = 0;
  for (int b = 0; b < branchCount; ++b) {
    const float t = (b + rng.uniform(0.f, 0.8f)) / branchCount;
    const float height = trunk.height * (0.45f + 0.4f * t);
    meanHeight += height / branchCount;
    const int variant =
        b + 2 >= branchCount ? 1 : rng.index(int(s.branches.size()));  // shorter ones near the top
    const float azimuth = 137.5f * b + rng.uniform(-20, 20), tilt = rng.uniform(45, 65);
    const int branch =
        scene.addNode(crown, fmt::format("branch_{}", b),
                      translate(0, height, 0) * rotateY(azimuth) * Transform::rotate(-tilt, {0, 0, 1}),
                      s.branches[variant]);
    const float length = s.branchLengths[variant];
    for (float along : {0.45f, 0.75f, 1.0f}) addLeafCluster(scene, s, branch, {0, along * length, 0}, rng);
  }
  addLeafCluster(scene, s, crown, {0, trunk.height * 0.97f, 0}, rng);
  animateCrown(scene, crown, trunk, meanHeight);
}

Scene generate(const GeneratorOptions& options) {
  Scene scene;
  setCommon(scene, "forest");
  Random rng(options.seed);
  Shared shared;
  addSharedMeshes(scene, shared, rng);

  const int trees = 4 * options.size;
  const int perRow = int(std::ceil(std::sqrt(double(trees))));
  const int rows = (trees + perRow - 1) / perRow;
  const float halfX = perRow * kSpacing / 2 + 6, halfZ = rows * kSpacing / 2 + 6;
  const int soil = scene.addMaterial(diffuse("forest_floor", {0.32f, 0.27f, 0.18f}));
  const int ground = scene.addMesh(buildPlane(halfX, halfZ, int(std::ceil(halfX / 0.75f)),
                                              int(std::ceil(halfZ / 0.75f)), false, "forest/ground", soil));
  scene.addNode(Scene::kRoot, "ground", {}, ground);
  const int woods = scene.addNode(Scene::kRoot, "trees");
  for (int i = 0; i < trees; ++i) {
    const float x = ((i % perRow) - (perRow - 1) / 2.f) * kSpacing + rng.uniform(-1.8f, 1.8f);
    const float z = ((i / perRow) - (rows - 1) / 2.f) * kSpacing + rng.uniform(-1.8f, 1.8f);
    addTree(scene, shared, woods, i, {x, 0, z}, rng);
  }

  const Vec3f centre{0, 0, 0};
  scene.quadLights.push_back(sunLight(centre, skyDirection(50, 30),
                                      std::max(300.f, 6 * std::hypot(halfX, halfZ)), 0.12f, {1, 0.94f, 0.82f},
                                      3.0f));
  scene.quadLights.push_back(calibratedQuadLight({0, 40, 0}, {0, -1, 0}, 2 * halfX, 2 * halfZ,
                                                 {0.7f, 0.8f, 1}, 0.6f, centre, {0, 1, 0}));
  // An aisle between two columns of trees, walked from the edge inwards, then risen.
  const float aisle = perRow % 2 ? kSpacing / 2 : 0;
  scene.cameraKeys = {
      cameraKey(0, {aisle, 1.7f, -halfZ + 1}, {aisle, 2.6f, 0}, 55),
      cameraKey(30, {aisle, 1.9f, -halfZ / 3}, {aisle + 4, 3, halfZ / 2}, 60),
      cameraKey(59, {aisle, 9 + halfZ / 4, -halfZ - 4}, {aisle, 0, -halfZ / 4}, 55),
  };
  scene.settings.background = {0.4f, 0.5f, 0.65f};
  finish(scene);
  return scene;
}

}  // namespace forest

}  // namespace razor::generators
