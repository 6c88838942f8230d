#include "razor/scene/generators/scenes.h"

#include "razor/scene/generators/cage_builder.h"

namespace razor::generators {

namespace courtyard {

constexpr float kPitch = 48;  // courtyard to courtyard
constexpr float kInner = 13.5f;  // half-width of the open square
constexpr float kBlockLength = 11;  // along the square's side
constexpr float kBlockDepth = 8;
constexpr float kFloorHeight = 3;
constexpr int kGroundCells = 35;  // per side of a courtyard's ground tile
constexpr int kOccupants = 6;

enum CellTag { kPier, kWindow, kBorder, kBase, kParapet };

// One building: a closed cage with recessed windows on all four sides and a roof terrace
// behind a parapet. Local frame: centred on x and z, standing on y = 0 (sunk 0.1 m), its
// courtyard side facing -z.
Mesh buildingShell(int floors, std::string name, int material) {
  LatticeBox box;
  LatticeAxis x(-kBlockLength / 2);
  x.add(0.3f, 1, kBorder).add(0.6f, 1, kPier);
  for (int w = 0; w < 5; ++w) x.add(1.2f, 1, kWindow).add(w < 4 ? 0.8f : 0.6f, 1, kPier);
  x.add(0.3f, 1, kBorder);
  LatticeAxis z(-kBlockDepth / 2);
  z.add(0.3f, 1, kBorder).add(1.1f, 1, kPier).add(1.2f, 1, kWindow).add(2.8f, 2, kPier);
  z.add(1.2f, 1, kWindow).add(1.1f, 1, kPier).add(0.3f, 1, kBorder);
  LatticeAxis y(-0.1f);
  y.add(0.1f, 1, kBase);
  for (int f = 0; f < floors; ++f) y.add(0.9f, 1, kPier).add(1.5f, 1, kWindow).add(0.6f, 1, kPier);
  y.add(0.5f, 1, kParapet);
  box.axes = {x, y, z};
  box.recessDepth = {0.25f, 0.25f, 0, 0.4f, 0.25f, 0.25f};
  box.recessed = [&box](int face, const std::array<int, 3>& c) {
    const auto& ax = box.axes;
    if (face == kPlusY) return ax[0].tag(c[0]) != kBorder && ax[2].tag(c[2]) != kBorder;  // terrace
    if (face == kMinusY) return false;
    const int along = face / 2 == 0 ? ax[2].tag(c[2]) : ax[0].tag(c[0]);
    return along == kWindow && ax[1].tag(c[1]) == kWindow;
  };
  return buildLatticeBox(box, std::move(name), SubdivisionScheme::Bilinear, material);
}

// The stone basin of the pool (its water is a separate mirror box inside the recess).
Mesh poolBasin(int material) {
  LatticeBox box;
  box.axes[0] = LatticeAxis(-4.5f).add(0.4f, 1, kBorder).add(8.2f, 8).add(0.4f, 1, kBorder);
  box.axes[1] = uniformAxis(-0.05f, 0.45f, 1);
  box.axes[2] = LatticeAxis(-3).add(0.4f, 1, kBorder).add(5.2f, 5).add(0.4f, 1, kBorder);
  box.recessDepth[kPlusY] = 0.3f;
  box.recessed = [](int face, const std::array<int, 3>&) { return face == kPlusY; };
  return buildLatticeBox(box, "courtyard/pool_basin", SubdivisionScheme::Bilinear, material);
}

struct Shared {
  std::vector<int> plasters;  // materials
  std::vector<int> shirts, trousers, skins;
  int ground = -1, basin = -1, water = -1, column = -1, porticoRoof = -1;  // meshes
  std::map<std::pair<int, int>, int> shells;  // (floors, material) -> mesh
  std::map<int, int> bodyBoxes;  // material -> unit box mesh
};

void addMaterials(Scene& scene, Shared& s) {
  const Vec3f plasters[] = {
      {0.72f, 0.62f, 0.48f}, {0.62f, 0.45f, 0.36f}, {0.68f, 0.68f, 0.62f}, {0.55f, 0.52f, 0.42f}};
  for (size_t i = 0; i < std::size(plasters); ++i)
    s.plasters.push_back(scene.addMaterial(diffuse(fmt::format("plaster_{}", i), plasters[i])));
  const Vec3f shirts[] = {{0.6f, 0.1f, 0.1f},
                          {0.1f, 0.25f, 0.6f},
                          {0.8f, 0.7f, 0.2f},
                          {0.2f, 0.5f, 0.25f},
                          {0.75f, 0.75f, 0.75f}};
  for (size_t i = 0; i < std::size(shirts); ++i)
    s.shirts.push_back(scene.addMaterial(diffuse(fmt::format("shirt_{}", i), shirts[i])));
  const Vec3f trousers[] = {{0.1f, 0.1f, 0.15f}, {0.3f, 0.25f, 0.2f}, {0.2f, 0.25f, 0.4f}};
  for (size_t i = 0; i < std::size(trousers); ++i)
    s.trousers.push_back(scene.addMaterial(diffuse(fmt::format("trousers_{}", i), trousers[i])));
  const Vec3f skins[] = {{0.8f, 0.6f, 0.5f}, {0.55f, 0.38f, 0.28f}, {0.35f, 0.22f, 0.15f}};
  for (size_t i = 0; i < std::size(skins); ++i)
    s.skins.push_back(scene.addMaterial(schlick(fmt::format("skin_{}", i), skins[i], 0.03f, 0.5f)));
}

void addSharedMeshes(Scene& scene, Shared& s) {
  const int paving = scene.addMaterial(diffuse("paving", {0.4f, 0.38f, 0.35f}));
  const int stone = scene.addMaterial(diffuse("basin_stone", {0.5f, 0.5f, 0.48f}));
  const int water = scene.addMaterial(mirror("pool_water", {0.8f, 0.85f, 0.9f}));
  const int marble = scene.addMaterial(schlick("polished_stone", {0.75f, 0.73f, 0.7f}, 0.04f, 0.15f));
  const float half = kPitch / 2;
  s.ground =
      scene.addMesh(buildPlane(half, half, kGroundCells, kGroundCells, false, "courtyard/ground", paving));
  s.basin = scene.addMesh(poolBasin(stone));
  s.water = scene.addMesh(buildBox({-4.08f, 0.16f, -2.58f}, {4.08f, 0.36f, 2.58f}, {1, 1, 1},
                                   "courtyard/pool_water", SubdivisionScheme::Bilinear, water));
  Tube column;
  column.sides = 8, column.segments = 4, column.bottom = -0.05f, column.height = 3.65f;
  column.radiusBottom = 0.24f, column.radiusTop = 0.2f;
  s.column = scene.addMesh(buildTube(column, "courtyard/column", SubdivisionScheme::Bilinear, marble));
  s.porticoRoof =
      scene.addMesh(buildBox({-5.3f, 3.55f, -6.5f}, {5.3f, 3.9f, -3.9f}, {8, 1, 2}, "courtyard/portico_roof",
                             SubdivisionScheme::Bilinear, s.plasters[2]));
}

int shellMesh(Scene& scene, Shared& s, int floors, int material) {
  auto [it, inserted] = s.shells.try_emplace({floors, material}, -1);
  if (inserted)
    it->second = scene.addMesh(
        buildingShell(floors, fmt::format("courtyard/building_f{}_m{}", floors, material), material));
  return it->second;
}

// A unit box x, z in [-0.5, 0.5], y in [-1, 0]: its pivot is the middle of its top, where a
// limb hangs from its joint.
int bodyBox(Scene& scene, Shared& s, int material) {
  auto [it, inserted] = s.bodyBoxes.try_emplace(material, -1);
  if (inserted)
    it->second = scene.addMesh(buildBox({-0.5f, -1, -0.5f}, {0.5f, 0, 0.5f}, {1, 1, 1},
                                        fmt::format("courtyard/body_m{}", material),
                                        SubdivisionScheme::Bilinear, material));
  return it->second;
}

// The eight buildings of a courtyard: centre and turn so that local -z faces the square.
struct Placement {
  float x, z, yaw;
  int side;  // 0 north/south, 1 east/west
};
std::array<Placement, 8> buildingPlacements() {
  const float c = kInner + kBlockDepth / 2, o = 2.5f + kBlockLength / 2;  // gates 5 m wide
  return {{{-o, c, 0, 0},
           {o, c, 0, 0},
           {-o, -c, 180, 0},
           {o, -c, 180, 0},
           {c, -o, 90, 1},
           {c, o, 90, 1},
           {-c, -o, -90, 1},
           {-c, o, -90, 1}}};
}

void addPortico(Scene& scene, const Shared& s, int building) {
  const int portico = scene.addNode(building, "portico");
  for (int i = 0; i < 4; ++i)
    scene.addNode(portico, fmt::format("column_{}", i), translate(-4.5f + 3 * i, 0, -6.1f), s.column);
  scene.addNode(portico, "portico_roof", {}, s.porticoRoof);
}

// A point on a rectangle of half extents (hx, hz) round the pool, `s` metres along it.
Vec3f ringPoint(float hx, float hz, float s) {
  const float perimeter = 4 * (hx + hz);
  s = std::fmod(s, perimeter);
  if (s < 0) s += perimeter;
  if (s < 2 * hx) return {-hx + s, 0, -hz};
  s -= 2 * hx;
  if (s < 2 * hz) return {hx, 0, -hz + s};
  s -= 2 * hz;
  if (s < 2 * hx) return {hx - s, 0, hz};
  return {-hx, 0, hz - (s - 2 * hx)};
}

// An occupant walks a loop round the pool (keys every 5 frames, turning to face the way it
// walks) swinging its arms and legs; body parts are children of the walking node.
void addOccupant(Scene& scene, Shared& s, int parent, int index, Random& rng) {
  const float hx = rng.uniform(6, 9.5f), hz = rng.uniform(5, 9.5f);
  const float start = rng.uniform(0, 4 * (hx + hz)), speed = rng.uniform(0.18f, 0.3f) * (rng.coin() ? 1 : -1);
  const float swing = rng.uniform(15, 28), phase = rng.coin() ? 1.f : -1.f;
  const int shirt = s.shirts[rng.index(int(s.shirts.size()))];
  const int trousers = s.trousers[rng.index(int(s.trousers.size()))];
  const int skin = s.skins[rng.index(int(s.skins.size()))];

  constexpr int kStep = 5;
  std::vector<Keyframe> walk;
  float heading = 0;
  for (int f = 0; f <= kFrameCount; f += kStep) {
    const Vec3f p = ringPoint(hx, hz, start + speed * f), q = ringPoint(hx, hz, start + speed * (f + kStep));
    float h = std::atan2(q.x - p.x, q.z - p.z) * 180 / kPi;  // rotating +z onto the walking direction
    if (!walk.empty()) h = heading + std::remainder(h - heading, 360.f);  // no spins through 360
    heading = h;
    walk.push_back(keyframe(float(f), p, h));
  }
  const int body = scene.addNode(parent, fmt::format("occupant_{}", index));
  animateNode(scene, body, std::move(walk));

  auto part = [&](const char* name, int material, Transform local) {
    return scene.addNode(body, name, local, bodyBox(scene, s, material));
  };
  part("torso", shirt, translate(0, 1.5f, 0) * Transform::scale({0.42f, 0.6f, 0.24f}));
  part("head", skin, translate(0, 1.76f, 0) * Transform::scale({0.2f, 0.24f, 0.22f}));
  auto limb = [&](const char* name, int material, Vec3f joint, Vec3f dims, float sign) {
    const int node = part(name, material, {});
    std::vector<Keyframe> keys;
    for (int f = 0, k = 0; f <= kFrameCount; f += kStep, ++k)
      keys.push_back(keyframe(float(f), joint, (k % 2 ? swing : -swing) * sign * phase, {1, 0, 0}, dims));
    animateNode(scene, node, std::move(keys));
  };
  limb("leg_left", trousers, {-0.11f, 0.92f, 0}, {0.17f, 0.92f, 0.19f}, 1);
  limb("leg_right", trousers, {0.11f, 0.92f, 0}, {0.17f, 0.92f, 0.19f}, -1);
  limb("arm_left", shirt, {-0.28f, 1.48f, 0}, {0.12f, 0.66f, 0.13f}, -1);
  limb("arm_right", shirt, {0.28f, 1.48f, 0}, {0.12f, 0.66f, 0.13f}, 1);
}

void addCourtyard(Scene& scene, Shared& s, int index, Vec3f origin, Random& rng) {
  const int yard =
      scene.addNode(Scene::kRoot, fmt::format("courtyard_{}", index), Transform::translate(origin));
  scene.addNode(yard, "ground", {}, s.ground);
  const int pool = scene.addNode(yard, "pool");
  scene.addNode(pool, "basin", {}, s.basin);
  scene.addNode(pool, "water", {}, s.water);

  // Heights are balanced per courtyard (the same multiset shuffled), so every courtyard has the
  // same base patch count and the total grows exactly linearly with size.
  std::vector<int> floors{2, 2, 3, 3, 3, 3, 4, 4};
  rng.shuffle(floors);
  const int porticoSide = rng.index(2);
  const int buildings = scene.addNode(yard, "buildings");
  const auto placements = buildingPlacements();
  for (size_t b = 0; b < placements.size(); ++b) {
    const Placement& p = placements[b];
    const int material = s.plasters[rng.index(int(s.plasters.size()))];
    const int building =
        scene.addNode(buildings, fmt::format("building_{}", b), translate(p.x, 0, p.z) * rotateY(p.yaw));
    scene.addNode(building, "shell", {}, shellMesh(scene, s, floors[b], material));
    if (p.side == porticoSide) addPortico(scene, s, building);
  }
  const int occupants = scene.addNode(yard, "occupants");
  for (int i = 0; i < kOccupants; ++i) addOccupant(scene, s, occupants, i, rng);
}

void addCameraPath(Scene& scene) {
  // Frame 0 stands in the west gate, in line with the gates of the first row.
  const Vec3f f0eye{-17, 1.6f, 0.4f}, f0target{90, 2.5f, 0.4f};
  scene.cameraKeys = {
      cameraKey(0, f0eye, f0target, 40),
      cameraKey(10, {-4, 2.5f, -7}, {12, 3, 9}, 55),
      cameraKey(20, {-6, 22, -26}, {2, 2, 4}, 55),
      cameraKey(30, {0, 70, -20}, {0, 0, 2}, 50),
      cameraKey(40, {-7, 1.8f, -5}, {12, 2.5f, 4}, 55),
      cameraKey(50, {5, 1.7f, 6}, {-4, 3, -12}, 55),
      cameraKey(59, f0eye, f0target, 40),
  };
}

void addLights(Scene& scene, int columns, int rows) {
  const Vec3f centre{(columns - 1) * kPitch / 2, 0, (rows - 1) * kPitch / 2};
  const float radius = 0.5f * kPitch * std::sqrt(float(columns * columns + rows * rows)) + 20;
  // Far enough that its irradiance varies little over the grid (about 15% at the corners).
  const float distance = std::max(300.f, 6 * radius);
  scene.quadLights.push_back(
      sunLight(centre, skyDirection(55, -35), distance, 0.12f, {1, 0.93f, 0.8f}, 3.0f));
  // A small cool lamp over the first courtyard's pool.
  scene.quadLights.push_back(
      calibratedQuadLight({0, 24, 0}, {0, -1, 0}, 4, 4, {0.8f, 0.9f, 1}, 0.7f, {0, 0, 0}, {0, 1, 0}));
}

Scene generate(const GeneratorOptions& options) {
  Scene scene;
  setCommon(scene, "courtyard");
  Random rng(options.seed);
  Shared shared;
  addMaterials(scene, shared);
  addSharedMeshes(scene, shared);
  const int columns = int(std::ceil(std::sqrt(double(options.size))));
  const int rows = (options.size + columns - 1) / columns;
  for (int i = 0; i < options.size; ++i)
    addCourtyard(scene, shared, i, {(i % columns) * kPitch, 0, (i / columns) * kPitch}, rng);
  addLights(scene, columns, rows);
  addCameraPath(scene);
  scene.settings.background = {0.35f, 0.45f, 0.6f};
  finish(scene);
  return scene;
}

}  // namespace courtyard

}  // namespace razor::generators
