#include "razor/scene/generators.h"
#include "razor/scene/irradiance.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "razor/core/error.h"

namespace razor {
namespace {

#if defined(__SANITIZE_ADDRESS__)
constexpr double kSlowdown = 10;  // sanitized builds run several times slower
#else
constexpr double kSlowdown = 1;
#endif

// A hash of everything a generator decides (FNV-1a over the bytes), for bit-exact comparison.
class Fingerprint {
 public:
  void bytes(const void* data, size_t n) {
    const auto* p = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < n; ++i) hash_ = (hash_ ^ p[i]) * 1099511628211ULL;
  }
  template <typename T>
  void value(const T& v) {
    bytes(&v, sizeof v);
  }
  template <typename T>
  void values(const std::vector<T>& v) {
    value(v.size());
    if (!v.empty()) bytes(v.data(), v.size() * sizeof(T));
  }
  void text(const std::string& s) { values(std::vector<char>(s.begin(), s.end())); }
  uint64_t hash() const { return hash_; }

 private:
  uint64_t hash_ = 14695981039346656037ULL;
};

uint64_t fingerprint(const Scene& scene) {
  Fingerprint f;
  for (const SceneNode& n : scene.nodes) {
    f.text(n.name);
    f.value(n.local.m), f.value(n.world.m), f.value(n.parent), f.value(n.mesh);
  }
  for (const Mesh& m : scene.meshes) {
    f.text(m.name);
    f.value(m.scheme), f.value(m.material);
    f.values(m.restPositions), f.values(m.positions), f.values(m.uvs);
    f.values(m.faceVertexCounts), f.values(m.faceVertexIndices), f.values(m.faceUvIndices);
    for (const MeshTag& t : m.tags) f.text(t.name), f.values(t.ints), f.values(t.floats);
  }
  for (const Material& m : scene.materials)
    f.text(m.name), f.value(m.type), f.value(m.albedo), f.value(m.displacement.kind);
  for (const QuadLight& l : scene.quadLights) f.value(l);
  for (const CameraKey& k : scene.cameraKeys)
    f.value(k.frame), f.value(k.camera.eye), f.value(k.camera.target);
  for (const NodeAnimation& a : scene.nodeAnimations) f.value(a.node), f.values(a.keys);
  for (const Deformation& d : scene.deformations) f.value(d);
  f.value(scene.frameCount), f.value(scene.film.width), f.value(scene.film.height);
  return f.hash();
}

bool finite(const Bounds3f& b) { return isFinite(b.lower) && isFinite(b.upper) && !b.empty(); }

bool startsWith(const std::string& s, const std::string& prefix) { return s.rfind(prefix, 0) == 0; }

// Unoccluded irradiance from a quad light of unit radiance.
float irradianceFromUnitLight(const QuadLight& light, Vec3f p, Vec3f n) {
  return float(unitQuadLightIrradiance(light, p, n, 64));
}

float mean(Vec3f v) { return (v.x + v.y + v.z) / 3; }

// The slab test: does the segment o + t d, t in (t0, t1), meet the box?
bool hits(const Bounds3f& b, Vec3f o, Vec3f d, float t0, float t1) {
  for (int a = 0; a < 3; ++a) {
    const float inv = 1 / d[a];
    float tn = (b.lower[a] - o[a]) * inv, tf = (b.upper[a] - o[a]) * inv;
    if (tn > tf) std::swap(tn, tf);
    t0 = std::max(t0, tn);
    t1 = std::min(t1, tf);
    if (t0 > t1) return false;
  }
  return true;
}

struct CameraFrame {
  Vec3f eye, forward, right, up;
  float tanHalf;
};
CameraFrame cameraFrame(const Camera& c) {
  CameraFrame f;
  f.eye = c.eye;
  f.forward = normalize(c.target - c.eye);
  f.right = normalize(cross(f.forward, c.up));
  f.up = cross(f.right, f.forward);
  f.tanHalf = std::tan(c.fovYDegrees * kPi / 360);
  return f;
}

// Mean number of building shells (their world boxes) a 16 x 16 grid of camera rays passes
// through: a proxy for depth complexity.
double shellsPerRay(const Scene& scene) {
  const CameraFrame c = cameraFrame(scene.camera);
  std::vector<Bounds3f> shells;
  for (const SceneNode& n : scene.nodes)
    if (n.name == "shell") shells.push_back(n.worldBounds);
  double total = 0;
  constexpr int kGrid = 16;
  for (int y = 0; y < kGrid; ++y)
    for (int x = 0; x < kGrid; ++x) {
      const float sx = (x + 0.5f) / kGrid * 2 - 1, sy = (y + 0.5f) / kGrid * 2 - 1;
      const Vec3f d = normalize(c.forward + c.right * (sx * c.tanHalf) + c.up * (sy * c.tanHalf));
      for (const Bounds3f& b : shells) total += hits(b, c.eye, d, 0, kInfinity);
    }
  return total / (kGrid * kGrid);
}

// Every world transform and deformed vertex, to tell whether animation changed anything.
std::vector<float> pose(const Scene& scene) {
  std::vector<float> p;
  for (const SceneNode& n : scene.nodes)
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 4; ++j) p.push_back(n.world.m[i][j]);
  for (const Mesh& m : scene.meshes)
    for (Vec3f v : m.positions) p.insert(p.end(), {v.x, v.y, v.z});
  return p;
}

// Open meshes by design: ground planes and leaves; everything else is a closed cage.
bool openByDesign(const Mesh& m) {
  return m.name.find("ground") != std::string::npos || m.name.find("leaves") != std::string::npos ||
         m.name == "displacement/plane";
}

SubdivisionScheme describedScheme(const std::string& scene, const Mesh& m) {
  if (scene == "forest")
    return m.name == "forest/ground" ? SubdivisionScheme::Bilinear : SubdivisionScheme::CatmullClark;
  if (scene == "displacement")
    return m.name == "displacement/plane" ? SubdivisionScheme::Bilinear : SubdivisionScheme::CatmullClark;
  return SubdivisionScheme::Bilinear;  // courtyard and shadow_wall: architecture
}

class EachGenerator : public ::testing::TestWithParam<std::string> {};

TEST(Generators, NamesAreListedAndRecognised) {
  EXPECT_EQ(generatorNames(),
            (std::vector<std::string>{"courtyard", "forest", "shadow_wall", "displacement"}));
  for (const std::string& name : generatorNames()) EXPECT_TRUE(isGeneratorName(name));
  EXPECT_FALSE(isGeneratorName("Courtyard"));
  EXPECT_FALSE(isGeneratorName(""));
}

TEST(Generators, UnknownNameThrowsListingValidNames) {
  try {
    generateScene("castle", {});
    FAIL() << "no error for an unknown generator";
  } catch (const Error& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("castle"), std::string::npos) << message;
    for (const std::string& name : generatorNames())
      EXPECT_NE(message.find(name), std::string::npos) << message;
  }
}

TEST(Generators, SizeOutOfRangeThrows) {
  for (int size : {0, -3, kMaxGeneratorSize + 1}) {
    try {
      generateScene("forest", {size, 1});
      FAIL() << "no error for size " << size;
    } catch (const Error& e) {
      const std::string message = e.what();
      EXPECT_NE(message.find(std::to_string(size)), std::string::npos) << message;
      EXPECT_NE(message.find("1..256"), std::string::npos) << message;
    }
  }
}

TEST_P(EachGenerator, SameSeedGivesIdenticalScene) {
  const Scene a = generateScene(GetParam(), {2, 7});
  const Scene b = generateScene(GetParam(), {2, 7});
  ASSERT_EQ(a.nodes.size(), b.nodes.size());
  ASSERT_EQ(a.meshes.size(), b.meshes.size());
  EXPECT_EQ(a.basePatchCount(), b.basePatchCount());
  for (size_t i = 0; i < a.meshes.size(); ++i) EXPECT_EQ(a.meshes[i].positions, b.meshes[i].positions);
  for (size_t i = 0; i < a.nodes.size(); ++i)
    EXPECT_EQ(std::memcmp(a.nodes[i].world.m, b.nodes[i].world.m, sizeof a.nodes[i].world.m), 0)
        << a.nodes[i].name;
  EXPECT_EQ(fingerprint(a), fingerprint(b));
}

TEST_P(EachGenerator, DifferentSeedGivesDifferentScene) {
  const Scene a = generateScene(GetParam(), {2, 7});
  const Scene b = generateScene(GetParam(), {2, 8});
  EXPECT_NE(fingerprint(a), fingerprint(b));
  EXPECT_NE(pose(a), pose(b)) << "the seed should move something";
}

TEST_P(EachGenerator, ValidatesWithFiniteBoundsAndPaperFrameSetup) {
  for (int size : {1, 4}) {
    const Scene scene = generateScene(GetParam(), {size, 3});
    EXPECT_NO_THROW(scene.validate());
    EXPECT_TRUE(finite(scene.bounds()));
    EXPECT_GT(scene.basePatchCount(), 0u);
    EXPECT_EQ(scene.film.width, 512);
    EXPECT_EQ(scene.film.height, 512);
    EXPECT_EQ(scene.frameCount, 60);
    EXPECT_FALSE(scene.cameraKeys.empty());
    EXPECT_EQ(scene.name, GetParam());
    for (const SceneNode& n : scene.nodes)
      if (n.mesh >= 0) {
        EXPECT_TRUE(finite(n.worldBounds)) << n.name;
      }
  }
}

TEST_P(EachGenerator, AnimationMovesSomethingAndKeepsBoundsFinite) {
  Scene scene = generateScene(GetParam(), {2, 5});
  const uint64_t atGeneration = fingerprint(scene);
  const std::vector<float> first = pose(scene);
  bool moved = false;
  for (float frame : {7.f, 15.f, 22.5f, 30.f, 45.f, 59.f}) {
    scene.animate(frame);
    EXPECT_TRUE(finite(scene.bounds())) << "frame " << frame;
    for (const Mesh& m : scene.meshes) EXPECT_TRUE(finite(m.objectBounds)) << m.name << " frame " << frame;
    moved = moved || pose(scene) != first;
  }
  EXPECT_TRUE(moved);
  scene.animate(0);  // the generator hands the scene over posed at frame 0
  EXPECT_EQ(fingerprint(scene), atGeneration);
}

TEST_P(EachGenerator, MeshesUseTheDescribedSchemes) {
  const Scene scene = generateScene(GetParam(), {1, 1});
  for (const Mesh& m : scene.meshes) {
    EXPECT_EQ(m.scheme, describedScheme(GetParam(), m)) << m.name;
    for (int n : m.faceVertexCounts) ASSERT_EQ(n, 4) << m.name << ": cages are built from quads";
  }
}

// Adjacent faces must share vertices (not duplicates) with consistent orientation: every
// directed edge appears once; in a closed cage every edge has both directions, the cage is a
// sphere (V - E + F = 2) and it faces outwards (positive volume).
TEST_P(EachGenerator, CagesAreConsistentlyOrientedAndClosed) {
  const Scene scene = generateScene(GetParam(), {1, 2});
  for (const Mesh& m : scene.meshes) {
    std::set<std::pair<int, int>> directed;
    double volume = 0;
    for (const QuadPatch& p : m.patches)
      for (int k = 0; k < 4; ++k) {
        const int a = p.v[k], b = p.v[(k + 1) % 4];
        ASSERT_NE(a, b) << m.name;
        EXPECT_TRUE(directed.insert({a, b}).second)
            << m.name << ": edge " << a << "-" << b << " twice in one direction";
      }
    for (const QuadPatch& p : m.patches) {
      const Vec3f a = m.restPositions[p.v[0]], b = m.restPositions[p.v[1]], c = m.restPositions[p.v[2]],
                  d = m.restPositions[p.v[3]];
      volume += dot(a, cross(b, c)) / 6.0 + dot(a, cross(c, d)) / 6.0;
    }
    if (openByDesign(m)) continue;
    size_t boundary = 0;
    for (const auto& [a, b] : directed) boundary += !directed.count({b, a});
    EXPECT_EQ(boundary, 0u) << m.name << " is not closed";
    const long euler = long(m.restPositions.size()) - long(directed.size() / 2) + long(m.patches.size());
    EXPECT_EQ(euler, 2) << m.name;
    EXPECT_GT(volume, 0) << m.name << " faces inwards";
  }
}

TEST_P(EachGenerator, BasePatchesGrowWithSize) {
  const size_t small = generateScene(GetParam(), {1, 1}).basePatchCount();
  const size_t large = generateScene(GetParam(), {4, 1}).basePatchCount();
  const double ratio = double(large) / double(small);
  std::printf("%s: %zu base patches at size 1, %zu at size 4 (x%.2f)\n", GetParam().c_str(), small, large,
              ratio);
  EXPECT_GT(ratio, 2.5);
  EXPECT_LT(ratio, 5.0);
}

TEST_P(EachGenerator, HasCalibratedAreaLights) {
  const Scene scene = generateScene(GetParam(), {1, 1});
  ASSERT_FALSE(scene.quadLights.empty());
  EXPECT_TRUE(scene.pointLights.empty());
  for (const QuadLight& l : scene.quadLights) {
    EXPECT_GT(l.area(), 0);
    EXPECT_TRUE(isFinite(l.radiance));
    EXPECT_GT(std::min({l.radiance.x, l.radiance.y, l.radiance.z}), 0);
  }
  // A Lambertian surface of albedo 0.5 at the frame-0 camera target reads a / pi * E. Facing
  // the main light it should be well exposed; facing up, neither black nor blown out.
  const Bounds3f bounds = scene.bounds();
  const Vec3f p = min(max(scene.cameraKeys.front().camera.target, bounds.lower), bounds.upper);
  const QuadLight& main = scene.quadLights.front();
  const Vec3f toMain = normalize(main.corner + (main.edge0 + main.edge1) * 0.5f - p);
  const float facing = 0.5f / kPi * mean(main.radiance) * irradianceFromUnitLight(main, p, toMain);
  float up = 0;
  for (const QuadLight& l : scene.quadLights)
    up += 0.5f / kPi * mean(l.radiance) * irradianceFromUnitLight(l, p, {0, 1, 0});
  EXPECT_GT(facing, 0.3f);
  EXPECT_LT(facing, 1.0f);
  EXPECT_GT(up, 0.08f);
  EXPECT_LT(up, 1.2f);
}

INSTANTIATE_TEST_SUITE_P(Generators, EachGenerator, ::testing::ValuesIn(generatorNames()),
                         [](const auto& info) { return info.param; });

TEST(Generators, CourtyardGrowsLinearly) {
  const size_t one = generateScene("courtyard", {1, 1}).basePatchCount();
  const size_t four = generateScene("courtyard", {4, 9}).basePatchCount();
  EXPECT_NEAR(double(four) / double(one), 4.0, 0.04);
}

TEST(Generators, Courtyard64MatchesPaperScaleQuickly) {
  const auto start = std::chrono::steady_clock::now();
  const Scene scene = generateScene("courtyard", {64, 1});
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const size_t patches = scene.basePatchCount();
  std::printf("courtyard 64: %zu base patches, %zu nodes, %zu meshes, generated in %.1f ms\n", patches,
              scene.nodes.size(), scene.meshes.size(), seconds * 1000);
  EXPECT_NEAR(double(patches), 605e3, 60.5e3);
  EXPECT_LT(seconds, 1.0 * kSlowdown);
  // Instancing: a few dozen cages serve thousands of nodes.
  EXPECT_LT(scene.meshes.size(), 50u);
  EXPECT_GT(scene.nodes.size(), 4000u);
}

TEST(Generators, CourtyardIsAHierarchyOfCourtyards) {
  const Scene scene = generateScene("courtyard", {6, 1});
  const SceneNode& root = scene.nodes[Scene::kRoot];
  ASSERT_EQ(root.children.size(), 6u);
  for (int yard : root.children) {
    EXPECT_TRUE(startsWith(scene.nodes[yard].name, "courtyard_"));
    std::map<std::string, int> names;
    std::vector<int> stack{yard};
    while (!stack.empty()) {
      const SceneNode& n = scene.nodes[stack.back()];
      stack.pop_back();
      ++names[n.name];
      stack.insert(stack.end(), n.children.begin(), n.children.end());
    }
    EXPECT_EQ(names["buildings"], 1);
    EXPECT_EQ(names["shell"], 8);
    EXPECT_EQ(names["column_0"], 4);  // porticos before the four buildings of two sides
    EXPECT_EQ(names["torso"], 6);
  }
  bool mirror = false, schlick = false;
  for (const Mesh& m : scene.meshes) {
    mirror = mirror || scene.materials[m.material].type == MaterialType::Mirror;
    schlick = schlick || scene.materials[m.material].type == MaterialType::Schlick;
  }
  EXPECT_TRUE(mirror);
  EXPECT_TRUE(schlick);
  EXPECT_EQ(scene.quadLights.size(), 2u);
}

TEST(Generators, CourtyardFrameZeroIsDeepAndFrameHalfIsShallow) {
  Scene scene = generateScene("courtyard", {16, 1});
  scene.animate(0);
  const double deep = shellsPerRay(scene);
  scene.animate(scene.frameCount / 2.f);
  const double shallow = shellsPerRay(scene);
  std::printf("courtyard 16: %.2f building boxes per ray at frame 0, %.2f at frame %d\n", deep, shallow,
              scene.frameCount / 2);
  EXPECT_GT(deep, 2 * shallow);
  EXPECT_LT(shallow, 2.0);
  EXPECT_LT(scene.camera.eye.y, 100.f);
  EXPECT_GT(scene.camera.eye.y, 30.f);  // looking down from above
}

TEST(Generators, ForestTrunksSwayAndCarryCreaseTags) {
  const Scene scene = generateScene("forest", {1, 4});
  int trunks = 0;
  for (size_t i = 0; i < scene.meshes.size(); ++i) {
    const Mesh& m = scene.meshes[i];
    if (!startsWith(m.name, "forest/trunk")) continue;
    ++trunks;
    std::set<std::pair<int, int>> edges;
    for (const QuadPatch& p : m.patches)
      for (int k = 0; k < 4; ++k) edges.insert(std::minmax(p.v[k], p.v[(k + 1) % 4]));
    ASSERT_FALSE(m.tags.empty()) << m.name;
    for (const MeshTag& t : m.tags) {
      EXPECT_EQ(t.name, "crease");
      ASSERT_EQ(t.ints.size(), 2u);
      ASSERT_EQ(t.floats.size(), 1u);
      EXPECT_GT(t.floats[0], 0);
      EXPECT_TRUE(edges.count(std::minmax(t.ints[0], t.ints[1]))) << "a crease must lie on an edge";
    }
    bool bends = false;
    for (const Deformation& d : scene.deformations)
      bends = bends || (d.mesh == int(i) && d.kind == Deformation::Kind::Bend);
    EXPECT_TRUE(bends) << m.name;
  }
  EXPECT_EQ(trunks, 3);
  int trees = 0;
  for (const SceneNode& n : scene.nodes) trees += startsWith(n.name, "tree_");
  EXPECT_EQ(trees, 4);
}

TEST(Generators, ShadowWallIsOffscreenAndCastsPenumbraOnTheForeground) {
  const Scene scene = generateScene("shadow_wall", {1, 1});
  const SceneNode* wall = nullptr;
  for (const SceneNode& n : scene.nodes)
    if (n.name == "wall") wall = &n;
  ASSERT_NE(wall, nullptr);
  const Bounds3f b = wall->worldBounds;
  const CameraFrame c = cameraFrame(scene.camera);
  for (int i = 0; i < 8; ++i) {
    const Vec3f corner{i & 1 ? b.upper.x : b.lower.x, i & 2 ? b.upper.y : b.lower.y,
                       i & 4 ? b.upper.z : b.lower.z};
    EXPECT_LT(dot(corner - c.eye, c.forward), 0) << "the wall must lie behind the camera";
  }
  const QuadLight& light = scene.quadLights.front();
  for (Vec3f p : {Vec3f{0, 0.01f, 0}, Vec3f{-2, 0.01f, -2}, Vec3f{2, 1, 1}}) {
    int blocked = 0;
    constexpr int k = 16;
    for (int i = 0; i < k; ++i)
      for (int j = 0; j < k; ++j) {
        const Vec3f q = light.corner + light.edge0 * ((i + 0.5f) / k) + light.edge1 * ((j + 0.5f) / k);
        blocked += hits(b, p, q - p, 0, 1);
      }
    EXPECT_GT(blocked, k * k / 20) << "no shadow at " << p.x << "," << p.y << "," << p.z;
    EXPECT_LT(blocked, k * k * 19 / 20) << "umbra, not penumbra, at " << p.x << "," << p.y << "," << p.z;
  }
  const size_t one = scene.meshes[wall->mesh].patches.size();
  const size_t sixteen = generateScene("shadow_wall", {16, 1}).basePatchCount();
  EXPECT_GT(double(sixteen) / double(one), 12.0) << "the wall's detail grows with size";
}

TEST(Generators, DisplacementMaterialsAreDisplaced) {
  const Scene scene = generateScene("displacement", {1, 1});
  int displaced = 0;
  for (const Mesh& m : scene.meshes) {
    const Displacement& d = scene.materials[m.material].displacement;
    if (d.kind == Displacement::Kind::None) continue;
    ++displaced;
    EXPECT_GT(d.amplitude, 0) << m.name;
    EXPECT_FALSE(m.uvs.empty()) << m.name;
  }
  EXPECT_EQ(displaced, int(scene.meshes.size()));
  ASSERT_FALSE(scene.deformations.empty());
  // The light grazes: at most 20 degrees above the horizon as seen from the centre.
  const QuadLight& light = scene.quadLights.front();
  const Vec3f toLight = normalize(light.corner + (light.edge0 + light.edge1) * 0.5f);
  EXPECT_LT(toLight.y, std::sin(20 * kPi / 180));
  EXPECT_GT(toLight.y, 0);
}

}  // namespace
}  // namespace razor
