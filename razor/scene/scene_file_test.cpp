#include "razor/testing/temp_dir.h"
#include "razor/scene/scene_file.h"

#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "razor/core/error.h"
#include "razor/scene/generators.h"
#include "razor/scene/obj_reader.h"

namespace razor {

namespace {

namespace fs = std::filesystem;

const std::string kScenes = RAZOR_SOURCE_DIR "/scenes";

using testing_support::TempDir;

const char* kQuadObj = "v 0 0 0\nv 1 0 0\nv 1 0 1\nv 0 0 1\nf 1 4 3 2\n";

// Writes scene.json (and quad.obj beside it) and returns the loader's message, empty if it loaded.
std::string loadError(const TempDir& dir, const std::string& json, std::string* file = nullptr) {
  dir.write("quad.obj", kQuadObj);
  const std::string path = dir.write("scene.json", json);
  if (file) *file = path;
  try {
    loadSceneFile(path);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

// Asserts that loading `json` fails with a message holding the file name and every part.
void expectError(const TempDir& dir, const std::string& json, std::initializer_list<std::string> parts) {
  std::string file;
  const std::string message = loadError(dir, json, &file);
  ASSERT_FALSE(message.empty()) << "loaded without error:\n" << json;
  EXPECT_EQ(message.rfind(file, 0), 0u) << "the message does not start with the file: " << message;
  for (const std::string& part : parts)
    EXPECT_NE(message.find(part), std::string::npos) << "'" << part << "' missing from: " << message;
}

// Equality of scenes -------------------------------------------------------------------------

void expectSameCamera(const Camera& a, const Camera& b) {
  EXPECT_EQ(a.eye, b.eye);
  EXPECT_EQ(a.target, b.target);
  EXPECT_EQ(a.up, b.up);
  EXPECT_EQ(a.fovYDegrees, b.fovYDegrees);
  EXPECT_EQ(a.aperture, b.aperture);
  EXPECT_EQ(a.focusDistance, b.focusDistance);
}

void expectSameTransform(const Transform& a, const Transform& b) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 4; ++j) EXPECT_EQ(a.m[i][j], b.m[i][j]) << "entry " << i << "," << j;
}

void expectSameKeys(const std::vector<Keyframe>& a, const std::vector<Keyframe>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].frame, b[i].frame);
    EXPECT_EQ(a[i].translate, b[i].translate);
    EXPECT_EQ(a[i].rotateAxis, b[i].rotateAxis);
    EXPECT_EQ(a[i].rotateDegrees, b[i].rotateDegrees);
    EXPECT_EQ(a[i].scale, b[i].scale);
  }
}

std::vector<const Deformation*> deformationsOf(const Scene& s, int mesh) {
  std::vector<const Deformation*> list;
  for (const Deformation& d : s.deformations)
    if (d.mesh == mesh) list.push_back(&d);
  return list;
}

void expectSameMesh(const Scene& sa, int ia, const Scene& sb, int ib) {
  const Mesh& a = sa.meshes[ia];
  const Mesh& b = sb.meshes[ib];
  EXPECT_EQ(a.scheme, b.scheme);
  EXPECT_EQ(sa.materials[a.material].name, sb.materials[b.material].name);
  EXPECT_EQ(a.restPositions, b.restPositions);
  EXPECT_EQ(a.uvs, b.uvs);
  EXPECT_EQ(a.faceVertexCounts, b.faceVertexCounts);
  EXPECT_EQ(a.faceVertexIndices, b.faceVertexIndices);
  EXPECT_EQ(a.faceUvIndices, b.faceUvIndices);
  ASSERT_EQ(a.tags.size(), b.tags.size());
  for (size_t i = 0; i < a.tags.size(); ++i) {
    EXPECT_EQ(a.tags[i].name, b.tags[i].name);
    EXPECT_EQ(a.tags[i].ints, b.tags[i].ints);
    EXPECT_EQ(a.tags[i].floats, b.tags[i].floats);
    EXPECT_EQ(a.tags[i].strings, b.tags[i].strings);
  }
  const auto da = deformationsOf(sa, ia), db = deformationsOf(sb, ib);
  ASSERT_EQ(da.size(), db.size());
  for (size_t i = 0; i < da.size(); ++i) {
    EXPECT_EQ(da[i]->kind, db[i]->kind);
    EXPECT_EQ(da[i]->axis, db[i]->axis);
    EXPECT_EQ(da[i]->amplitude, db[i]->amplitude);
    EXPECT_EQ(da[i]->wavelength, db[i]->wavelength);
    EXPECT_EQ(da[i]->speed, db[i]->speed);
  }
}

const NodeAnimation* animationOf(const Scene& s, int node) {
  const NodeAnimation* found = nullptr;
  for (const NodeAnimation& a : s.nodeAnimations)
    if (a.node == node) found = &a;
  return found;
}

// Walks both hierarchies together (children keep their order), so the order in which a
// generator added the nodes does not matter. Names must agree; a name used twice in `a` may
// come back made unique ("leaf" as "leaf_2").
void expectSameSubtree(const Scene& a, int ia, const Scene& b, int ib, std::map<int, int>& meshAtoB) {
  const SceneNode& na = a.nodes[ia];
  const SceneNode& nb = b.nodes[ib];
  SCOPED_TRACE("node " + na.name);
  EXPECT_EQ(nb.name.rfind(na.name, 0), 0u) << nb.name;
  const NodeAnimation* aa = animationOf(a, ia);
  const NodeAnimation* ab = animationOf(b, ib);
  ASSERT_EQ(aa == nullptr, ab == nullptr);
  if (aa) expectSameKeys(aa->keys, ab->keys);
  else expectSameTransform(na.local, nb.local);
  ASSERT_EQ(na.mesh < 0, nb.mesh < 0);
  if (na.mesh >= 0) {
    expectSameMesh(a, na.mesh, b, nb.mesh);
    // Sharing is kept: one mesh in a is one mesh in b.
    auto [it, inserted] = meshAtoB.emplace(na.mesh, nb.mesh);
    EXPECT_EQ(it->second, nb.mesh);
  }
  ASSERT_EQ(na.children.size(), nb.children.size());
  for (size_t c = 0; c < na.children.size(); ++c) expectSameSubtree(a, na.children[c], b, nb.children[c], meshAtoB);
}

void expectSameNodes(const Scene& a, const Scene& b) {
  ASSERT_EQ(a.nodes.size(), b.nodes.size());
  std::set<std::string> names;
  for (size_t i = 1; i < b.nodes.size(); ++i) EXPECT_TRUE(names.insert(b.nodes[i].name).second) << b.nodes[i].name;
  const SceneNode& rootA = a.nodes[Scene::kRoot];
  const SceneNode& rootB = b.nodes[Scene::kRoot];
  ASSERT_EQ(rootA.children.size(), rootB.children.size());
  std::map<int, int> meshAtoB;
  for (size_t c = 0; c < rootA.children.size(); ++c) expectSameSubtree(a, rootA.children[c], b, rootB.children[c], meshAtoB);
  EXPECT_EQ(a.meshes.size(), b.meshes.size());
}

void expectSameScenes(const Scene& a, const Scene& b) {
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.frameCount, b.frameCount);
  expectSameCamera(a.camera, b.camera);
  ASSERT_EQ(a.cameraKeys.size(), b.cameraKeys.size());
  for (size_t i = 0; i < a.cameraKeys.size(); ++i) {
    EXPECT_EQ(a.cameraKeys[i].frame, b.cameraKeys[i].frame);
    expectSameCamera(a.cameraKeys[i].camera, b.cameraKeys[i].camera);
  }
  EXPECT_EQ(a.film.width, b.film.width);
  EXPECT_EQ(a.film.height, b.film.height);
  EXPECT_EQ(a.film.samplesPerPixel, b.film.samplesPerPixel);
  EXPECT_EQ(a.settings.quality, b.settings.quality);
  EXPECT_EQ(a.settings.shadowRays, b.settings.shadowRays);
  EXPECT_EQ(a.settings.aoRays, b.settings.aoRays);
  EXPECT_EQ(a.settings.micropolygonPixels, b.settings.micropolygonPixels);
  EXPECT_EQ(a.settings.maxDepth, b.settings.maxDepth);
  EXPECT_EQ(a.settings.background, b.settings.background);
  EXPECT_EQ(a.settings.effects, b.settings.effects);
  ASSERT_EQ(a.materials.size(), b.materials.size());
  for (size_t i = 0; i < a.materials.size(); ++i) {
    const Material &ma = a.materials[i], &mb = b.materials[i];
    EXPECT_EQ(ma.name, mb.name);
    EXPECT_EQ(ma.type, mb.type);
    EXPECT_EQ(ma.albedo, mb.albedo);
    EXPECT_EQ(ma.texture, mb.texture);
    EXPECT_EQ(ma.reflectance, mb.reflectance);
    EXPECT_EQ(ma.roughness, mb.roughness);
    EXPECT_EQ(ma.bumpTexture, mb.bumpTexture);
    EXPECT_EQ(ma.bumpScale, mb.bumpScale);
    EXPECT_EQ(ma.displacement.kind, mb.displacement.kind);
    EXPECT_EQ(ma.displacement.amplitude, mb.displacement.amplitude);
    EXPECT_EQ(ma.displacement.frequency, mb.displacement.frequency);
    EXPECT_EQ(ma.displacement.texture, mb.displacement.texture);
  }
  ASSERT_EQ(a.quadLights.size(), b.quadLights.size());
  for (size_t i = 0; i < a.quadLights.size(); ++i) {
    EXPECT_EQ(a.quadLights[i].corner, b.quadLights[i].corner);
    EXPECT_EQ(a.quadLights[i].edge0, b.quadLights[i].edge0);
    EXPECT_EQ(a.quadLights[i].edge1, b.quadLights[i].edge1);
    EXPECT_EQ(a.quadLights[i].radiance, b.quadLights[i].radiance);
  }
  ASSERT_EQ(a.pointLights.size(), b.pointLights.size());
  for (size_t i = 0; i < a.pointLights.size(); ++i) {
    EXPECT_EQ(a.pointLights[i].position, b.pointLights[i].position);
    EXPECT_EQ(a.pointLights[i].intensity, b.pointLights[i].intensity);
  }
  EXPECT_EQ(a.deformations.size(), b.deformations.size());
  expectSameNodes(a, b);
}

int nodeNamed(const Scene& s, const std::string& name) {
  for (size_t i = 0; i < s.nodes.size(); ++i)
    if (s.nodes[i].name == name) return int(i);
  ADD_FAILURE() << "no node " << name;
  return 0;
}

// The example scenes ---------------------------------------------------------------------------

TEST(SceneFile, LoadsTheCornellBox) {
  const Scene s = loadSceneFile(kScenes + "/cornell/scene.json");
  EXPECT_EQ(s.name, "cornell");
  EXPECT_EQ(s.nodes.size(), 8u);  // root, room + 3 walls, tall box, short box, blob
  EXPECT_EQ(s.meshes.size(), 6u);  // box.obj thrice: mirror, white (bilinear), glossy (Catmull-Clark)
  EXPECT_EQ(s.materials.size(), 5u);
  EXPECT_EQ(s.quadLights.size(), 1u);
  EXPECT_TRUE(s.pointLights.empty());
  EXPECT_EQ(s.basePatchCount(), 3u + 1 + 1 + 6 * 3);
  EXPECT_EQ(s.materials[3].type, MaterialType::Mirror);
  EXPECT_EQ(s.materials[4].type, MaterialType::Schlick);
  EXPECT_EQ(s.materials[4].roughness, 0.2f);
  const Mesh& blob = s.meshes[s.nodes[nodeNamed(s, "blob")].mesh];
  EXPECT_EQ(blob.scheme, SubdivisionScheme::CatmullClark);
  EXPECT_EQ(s.materials[blob.material].name, "glossy");
  EXPECT_EQ(s.settings.effects.size(), 3u);
  EXPECT_EQ(s.quadLights[0].normal(), Vec3f(0, -1, 0));
  // The room's bounds: 2 x 2 x 2 (the conservative margin aside).
  EXPECT_NEAR(s.bounds().lower.x, -1, 1e-4);
  EXPECT_NEAR(s.bounds().upper.y, 2, 1e-4);
}

TEST(SceneFile, LoadsThePlaneUnderALight) {
  const Scene s = loadSceneFile(kScenes + "/plane_under_light/scene.json");
  ASSERT_EQ(s.meshes.size(), 1u);
  ASSERT_EQ(s.quadLights.size(), 1u);
  const QuadLight& light = s.quadLights[0];
  EXPECT_EQ(light.radiance, Vec3f(10.f));
  EXPECT_EQ(light.area(), 1.f);
  EXPECT_EQ(light.normal(), Vec3f(0, -1, 0));
  EXPECT_EQ(light.corner.y, 1.f);
  EXPECT_EQ(s.materials[s.meshes[0].material].albedo, Vec3f(0.5f));
  EXPECT_EQ(s.meshes[0].patches.size(), 1u);
  EXPECT_EQ(s.meshes[0].uvs.size(), 4u);
  EXPECT_EQ(s.meshes[0].normals[0], Vec3f(0, 1, 0));
  EXPECT_EQ(s.meshes[0].objectBounds.diagonal(), Vec3f(10, 0, 10));
  EXPECT_EQ(s.camera.eye, Vec3f(0, 8, 0));
  EXPECT_EQ(s.camera.fovYDegrees, 60.f);
  EXPECT_EQ(s.film.samplesPerPixel, 16);
}

TEST(SceneFile, LoadsTheAnimation) {
  Scene s = loadSceneFile(kScenes + "/anim/scene.json");
  EXPECT_EQ(s.frameCount, 8);
  EXPECT_EQ(s.nodes.size(), 5u);
  EXPECT_EQ(s.meshes.size(), 3u);
  ASSERT_EQ(s.nodeAnimations.size(), 1u);
  ASSERT_EQ(s.deformations.size(), 1u);
  ASSERT_EQ(s.cameraKeys.size(), 2u);
  EXPECT_EQ(s.pointLights.size(), 1u);
  // Keys inherit what they do not give from the camera.
  EXPECT_EQ(s.cameraKeys[0].camera.target, s.camera.target);
  EXPECT_EQ(s.cameraKeys[1].camera.fovYDegrees, 40.f);
  const Mesh& flag = s.meshes[s.deformations[0].mesh];
  EXPECT_EQ(flag.scheme, SubdivisionScheme::CatmullClark);
  ASSERT_EQ(flag.tags.size(), 2u);
  EXPECT_EQ(flag.tags[1].name, "crease");
  EXPECT_EQ(flag.tags[1].ints.size(), 8u);

  // Loaded at frame 0: the box under its parent's fixed translation.
  const int box = nodeNamed(s, "sliding_box");
  EXPECT_EQ(s.nodes[box].world.point(Vec3f(0.f)), Vec3f(-1.5f, 0.5f, 0.5f));
  s.animate(7);
  EXPECT_EQ(s.nodes[box].world.point(Vec3f(0.f)), Vec3f(1.5f, 0.5f, 0.5f));
  EXPECT_NEAR(s.nodes[box].world.vector(Vec3f(1, 0, 0)).z, -1, 1e-6);  // turned 90 degrees
  EXPECT_EQ(s.camera.eye, Vec3f(1, 2.5f, 6));
  s.animate(2);
  const Mesh& deformed = s.meshes[s.deformations[0].mesh];
  EXPECT_NE(deformed.positions, deformed.restPositions);
}

// Instancing and defaults -----------------------------------------------------------------------

TEST(SceneFile, NodesShareAMeshWhenFileSchemeMaterialAndDeformationAgree) {
  TempDir dir;
  dir.write("box.obj", kQuadObj);
  const std::string wave = R"({"kind": "wave", "amplitude": 0.1})";
  const std::string path = dir.write("scene.json", fmt::format(R"({{
    "materials": {{"white": {{}}, "red": {{"albedo": [0.5, 0, 0]}}}},
    "nodes": [
      {{"name": "a", "mesh": {{"file": "box.obj", "material": "white"}}}},
      {{"name": "b", "mesh": {{"file": "./box.obj", "material": "white"}}, "transform": {{"translate": [2, 0, 0]}}}},
      {{"name": "c", "mesh": {{"file": "box.obj", "material": "red"}}}},
      {{"name": "d", "mesh": {{"file": "box.obj", "material": "white"}}, "deformation": {}}},
      {{"name": "e", "mesh": {{"file": "box.obj", "material": "white"}}, "deformation": {}}},
      {{"name": "f", "mesh": {{"file": "box.obj", "material": "white", "scheme": "catmull-clark"}}}}
    ]}})", wave, wave));
  const Scene s = loadSceneFile(path);
  auto meshOf = [&](const char* name) { return s.nodes[nodeNamed(s, name)].mesh; };
  EXPECT_EQ(meshOf("a"), meshOf("b"));
  EXPECT_NE(meshOf("a"), meshOf("c"));
  EXPECT_NE(meshOf("a"), meshOf("d"));  // a deformed instance gets its own copy
  EXPECT_EQ(meshOf("d"), meshOf("e"));  // deformed alike: one copy, deformed once per frame
  EXPECT_NE(meshOf("a"), meshOf("f"));
  EXPECT_EQ(s.meshes.size(), 4u);
  ASSERT_EQ(s.deformations.size(), 1u);
  EXPECT_EQ(s.deformations[0].mesh, meshOf("d"));
  EXPECT_EQ(s.basePatchCount(), 6u);
}

TEST(SceneFile, OmittedFieldsTakeTheirDefaults) {
  TempDir dir;
  dir.write("quad.obj", kQuadObj);
  const Scene s = loadSceneFile(dir.write("scene.json", R"({"nodes": [{"mesh": {"file": "quad.obj"}}]})"));
  EXPECT_EQ(s.name, fs::path(dir.path("x")).parent_path().filename().string());  // "scene.json" takes its folder's name
  EXPECT_EQ(s.frameCount, 1);
  ASSERT_EQ(s.nodes.size(), 2u);
  EXPECT_EQ(s.nodes[1].name, "nodes[0]");
  ASSERT_EQ(s.materials.size(), 1u);
  EXPECT_EQ(s.materials[0].name, "default");
  EXPECT_EQ(s.materials[0].albedo, Vec3f(0.5f));
  EXPECT_EQ(s.meshes[0].scheme, SubdivisionScheme::Bilinear);
  EXPECT_EQ(s.film.width, Film().width);
  EXPECT_EQ(s.camera.fovYDegrees, Camera().fovYDegrees);
  EXPECT_EQ(s.settings.quality, "balanced");
  EXPECT_TRUE(s.quadLights.empty());
}

// Saving --------------------------------------------------------------------------------------

TEST(SceneFile, ExampleScenesSurviveSaveAndLoad) {
  for (const char* name : {"cornell", "plane_under_light", "anim"}) {
    SCOPED_TRACE(name);
    TempDir dir;
    const Scene original = loadSceneFile(kScenes + "/" + name + "/scene.json");
    saveSceneFile(original, dir.path("export"));
    const Scene again = loadSceneFile(dir.path("export/scene.json"));
    expectSameScenes(original, again);
    // Saving the reloaded scene writes the same text: nothing drifts.
    saveSceneFile(again, dir.path("export2"));
    std::ifstream first(dir.path("export/scene.json")), second(dir.path("export2/scene.json"));
    std::stringstream a, b;
    a << first.rdbuf();
    b << second.rdbuf();
    EXPECT_EQ(a.str(), b.str());
  }
}

// A scene as a generator makes it: nodes added out of depth-first order, meshes built in code,
// textures, several deformations of one mesh, awkward floats.
Scene generatedScene(const TempDir& dir) {
  Scene s;
  s.name = "generated";
  s.frameCount = 24;
  s.camera.eye = {0.1f, 2.3f, 7.7f};
  s.camera.fovYDegrees = 33.3f;
  s.camera.aperture = 0.01f;
  s.cameraKeys.push_back({0, s.camera});
  Camera later = s.camera;
  later.eye = {1.0f / 3.0f, 2, 7};
  s.cameraKeys.push_back({23, later});
  s.film = {320, 200, 64};
  s.settings.quality = "high";
  s.settings.shadowRays = 8;
  s.settings.aoRays = 16;
  s.settings.micropolygonPixels = 0.75f;
  s.settings.maxDepth = 6;
  s.settings.background = {0.1f, 0.2f, 0.3f};
  s.settings.effects = {{"ambient_occlusion", true}, {"depth_of_field", false}};
  Material textured;
  textured.name = "textured";
  textured.texture = dir.write("textures/wood.exr", "not really an image");
  textured.bumpTexture = dir.write("textures/bump.exr", "");
  textured.bumpScale = 0.02f;
  textured.displacement = {Displacement::Kind::Texture, 0.05f, 2, dir.write("textures/height.exr", "")};
  const int texturedIndex = s.addMaterial(textured);
  Material shiny;
  shiny.name = "shiny";
  shiny.type = MaterialType::Schlick;
  shiny.roughness = 0.1f;
  shiny.reflectance = Vec3f(0.04f);
  shiny.displacement = {Displacement::Kind::Noise, -0.01f, 7.5f, ""};
  const int shinyIndex = s.addMaterial(shiny);
  s.quadLights.push_back({{-1, 3, -1}, {2, 0, 0}, {0, 0, 2}, {5, 4, 3}});
  s.pointLights.push_back({{1, 1, 1}, {0.5f, 0.5f, 0.5f}});

  Mesh grid;
  grid.name = "grid plane";  // a blank: the writer picks a file name without it
  grid.scheme = SubdivisionScheme::CatmullClark;
  grid.material = texturedIndex;
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 3; ++i) {
      grid.restPositions.push_back({i * 0.1f, 0, j * 0.7f});
      grid.uvs.push_back({i / 2.f, j / 2.f});
    }
  for (int j = 0; j < 2; ++j)
    for (int i = 0; i < 2; ++i) {
      const int a = i + 3 * j;
      grid.faceVertexCounts.push_back(4);
      for (int v : {a, a + 3, a + 4, a + 1}) {
        grid.faceVertexIndices.push_back(v);
        grid.faceUvIndices.push_back(v);
      }
    }
  grid.tags.push_back({"crease", {1, 4}, {3.5f}, {}, 0});
  grid.tags.push_back({"interpolateboundary", {1}, {}, {}, 0});
  const int gridMesh = s.addMesh(grid);
  Mesh tri;
  tri.name = "tri";
  tri.material = shinyIndex;
  tri.restPositions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  tri.faceVertexCounts = {3};
  tri.faceVertexIndices = {0, 1, 2};
  const int triMesh = s.addMesh(tri);

  const int group = s.addNode(Scene::kRoot, "group", Transform::translate({0, 1, 0}));
  const int other = s.addNode(Scene::kRoot, "other", Transform::rotate(30, {1, 1, 0}) * Transform::scale({1, 2, 3}));
  s.addNode(group, "grid_a", {}, gridMesh);
  s.addNode(other, "tri_a", Transform::translate({0.3f, 0, 0}), triMesh);
  s.addNode(group, "grid_b", Transform::translate({5, 0, 0}), gridMesh);  // the same deformed mesh
  const int spinning = s.addNode(other, "spinning", {}, triMesh);
  NodeAnimation spin;
  spin.node = spinning;
  spin.keys = {{0, {0, 0, 0}, {0, 0, 1}, 0, Vec3f(1.f)}, {12, {1, 0, 0}, {0, 0, 1}, 180, Vec3f(0.5f)}};
  s.nodeAnimations.push_back(spin);
  s.nodes[spinning].local = spin.at(0);
  s.deformations.push_back({Deformation::Kind::Wave, gridMesh, {0, 1, 0}, 0.1f, 0.5f, 0.04f});
  s.deformations.push_back({Deformation::Kind::Bend, gridMesh, {1, 0, 0}, 0.2f, 2, 0.01f});
  s.updateWorld();
  return s;
}

TEST(SceneFile, GeneratedSceneSurvivesSaveAndLoad) {
  TempDir dir;
  const Scene original = generatedScene(dir);
  saveSceneFile(original, dir.path("export"));
  EXPECT_TRUE(fs::exists(dir.path("export/grid_plane.obj")));
  EXPECT_TRUE(fs::exists(dir.path("export/tri.obj")));
  const Scene again = loadSceneFile(dir.path("export/scene.json"));
  expectSameScenes(original, again);
  // The textures are named relative to the export, so the folder pair can move together.
  std::ifstream json(dir.path("export/scene.json"));
  const auto document = nlohmann::json::parse(json);
  EXPECT_EQ(document["materials"]["textured"]["texture"], "../textures/wood.exr");
}

TEST(SceneFile, ProceduralScenesSurviveSaveAndLoad) {
  // How generated scenes are exported for other renderers: every generator's scene comes back
  // the same, and animates the same.
  for (const std::string& name : generatorNames()) {
    SCOPED_TRACE(name);
    TempDir dir;
    Scene original = generateScene(name, {2, 7});
    saveSceneFile(original, dir.path("export"));
    Scene again = loadSceneFile(dir.path("export/scene.json"));
    expectSameScenes(original, again);
    for (float frame : {0.f, 13.5f, float(original.frameCount - 1)}) {
      original.animate(frame);
      again.animate(frame);
      for (int axis = 0; axis < 3; ++axis) {
        EXPECT_NEAR(original.bounds().lower[axis], again.bounds().lower[axis], 1e-4f);
        EXPECT_NEAR(original.bounds().upper[axis], again.bounds().upper[axis], 1e-4f);
      }
    }
  }
}

// Errors: each names the file and the line and column or the field -------------------------------

TEST(SceneFileErrors, JsonSyntaxErrorsGiveLineAndColumn) {
  TempDir dir;
  expectError(dir, "{\n  \"film\": {\"width\": 10,,\n}", {":2:24: JSON syntax error", "unexpected ','"});
  expectError(dir, "{\"film\": {\"width\": 1", {":1:", "JSON syntax error"});  // truncated
  expectError(dir, "{\n\"film\": {\"width\": NaN}}", {":2:19: JSON syntax error"});
  expectError(dir, "", {":1:1: JSON syntax error"});
  expectError(dir, "{\n\n \"frames\": 1e400}", {":3:12: the number 1e400 is too large"});
}

TEST(SceneFileErrors, TheDocumentMustBeAnObject) {
  TempDir dir;
  expectError(dir, "[1, 2]", {"expected the scene as a JSON object"});
}

TEST(SceneFileErrors, UnknownKeysAreNamedWithTheValidOnes) {
  TempDir dir;
  expectError(dir, R"({"flim": {}})",
              {"field 'flim': unknown key (did you mean \"film\"?); valid keys here: \"name\", \"frames\"", "\"nodes\""});
  expectError(dir, R"({"materials": {"red": {"colour": [1, 0, 0]}}})",
              {"field 'materials.red.colour': unknown key", "\"albedo\""});
  expectError(dir, R"({"nodes": [{"name": "a", "children": [{"mesh": {"file": "quad.obj", "schema": "bilinear"}}]}]})",
              {"field 'nodes[0].children[0].mesh.schema': unknown key (did you mean \"scheme\"?)"});
}

TEST(SceneFileErrors, WrongTypesSayWhatWasExpected) {
  TempDir dir;
  expectError(dir, R"({"film": {"width": "big"}})", {"field 'film.width': expected an integer from 1 to 32768, got string \"big\""});
  expectError(dir, R"({"camera": {"eye": [1, 2]}})", {"field 'camera.eye': expected an array of 3 numbers", "of 2 elements"});
  expectError(dir, R"({"camera": {"eye": [1, true, 2]}})", {"field 'camera.eye[1]': expected a finite number, got boolean true"});
  expectError(dir, R"({"render": {"effects": {"mirror": "yes"}}})", {"field 'render.effects.mirror': expected true or false"});
  expectError(dir, R"({"nodes": {"name": "a"}})", {"field 'nodes': expected an array"});
  expectError(dir, R"({"materials": [1]})", {"field 'materials': expected an object of named materials"});
  expectError(dir, R"({"film": {"spp": 2.5}})", {"field 'film.spp': expected an integer from 0 to 65536, got 2.5"});
  expectError(dir, R"({"name": 7})", {"field 'name': expected a string, got number 7"});
}

TEST(SceneFileErrors, NumbersOutOfRange) {
  TempDir dir;
  expectError(dir, R"({"film": {"width": 0}})", {"field 'film.width': expected an integer from 1 to 32768, got 0"});
  expectError(dir, R"({"film": {"height": 40000}})", {"field 'film.height'", "got 40000"});
  expectError(dir, R"({"film": {"spp": -1}})", {"field 'film.spp'", "got -1"});
  expectError(dir, R"({"film": {"spp": 70000}})", {"field 'film.spp'", "got 70000"});
  expectError(dir, R"({"camera": {"fov": 0}})", {"field 'camera.fov': expected a number greater than 0 and less than 180"});
  expectError(dir, R"({"camera": {"fov": 180}})", {"field 'camera.fov'"});
  expectError(dir, R"({"lights": [{"type": "quad", "radiance": [1, -2, 1]}]})",
              {"field 'lights[0].radiance[1]': expected a number of at least 0, got -2"});
  expectError(dir, R"({"lights": [{"type": "point", "intensity": [1, 1, -0.5]}]})", {"field 'lights[0].intensity[2]'"});
  expectError(dir, R"({"materials": {"m": {"albedo": [1.5, 0, 0]}}})", {"field 'materials.m.albedo[0]': expected a number from 0 to 1"});
  expectError(dir, R"({"camera": {"eye": [0, 0, 1e39]}})", {"field 'camera.eye[2]'", "got 1e+39"});  // not a float
  expectError(dir, R"({"frames": 0})", {"field 'frames'"});
  expectError(dir, R"({"render": {"max_depth": 100}})", {"field 'render.max_depth'"});
  expectError(dir, R"({"render": {"shadow_rays": -1}})", {"field 'render.shadow_rays'"});
  expectError(dir, R"({"render": {"background": [0, 0, -1]}})", {"field 'render.background[2]'"});
  expectError(dir, R"({"nodes": [{"mesh": {"file": "quad.obj"}, "deformation": {"kind": "wave", "wavelength": 0}}]})",
              {"field 'nodes[0].deformation.wavelength': expected a number greater than 0"});
}

TEST(SceneFileErrors, ChoicesListTheValidValues) {
  TempDir dir;
  std::string file;
  const std::string message = loadError(dir, R"({"nodes": [{"mesh": {"file": "quad.obj", "scheme": "loop"}}]})", &file);
  EXPECT_EQ(message, file + ": field 'nodes[0].mesh.scheme': expected \"bilinear\" or \"catmull-clark\", got \"loop\"");
  expectError(dir, R"({"materials": {"m": {"type": "glass"}}})",
              {"field 'materials.m.type': expected \"diffuse\", \"mirror\" or \"schlick\", got \"glass\""});
  expectError(dir, R"({"render": {"quality": "ultra"}})", {"field 'render.quality': expected \"fast\", \"balanced\", \"high\" or \"batch\""});
  expectError(dir, R"({"lights": [{"type": "spot"}]})", {"field 'lights[0].type'", "\"quad\" or \"point\""});
  expectError(dir, R"({"lights": [{"corner": [0, 0, 0]}]})", {"field 'lights[0]': a light needs a 'type'"});
  expectError(dir, R"({"materials": {"m": {"displacement": {"kind": "bumps"}}}})", {"field 'materials.m.displacement.kind'", "\"waves\""});
  expectError(dir, R"({"render": {"effects": {"fog": true}}})",
              {"field 'render.effects.fog': unknown effect; valid effects: \"soft_shadows\"", "\"depth_of_field\""});
}

TEST(SceneFileErrors, UnknownMaterial) {
  TempDir dir;
  expectError(dir, R"({"materials": {"red": {}}, "nodes": [{"mesh": {"file": "quad.obj", "material": "gold"}}]})",
              {"field 'nodes[0].mesh.material': unknown material \"gold\" (defined: \"red\")"});
}

TEST(SceneFileErrors, MissingFilesNameTheResolvedPath) {
  TempDir dir;
  std::string file;
  const std::string message = loadError(dir, R"({"nodes": [{"mesh": {"file": "missing.obj"}}]})", &file);
  const std::string resolved = (fs::absolute(dir.path()) / "missing.obj").lexically_normal().string();
  EXPECT_EQ(message, file + ": field 'nodes[0].mesh.file': cannot open 'missing.obj' (resolved to " + resolved + ")");
  expectError(dir, R"({"materials": {"m": {"texture": "wood.exr"}}})", {"field 'materials.m.texture': cannot open 'wood.exr'"});
  expectError(dir, R"({"nodes": [{"mesh": {"file": "."}}]})", {"field 'nodes[0].mesh.file': cannot open '.'"});
  expectError(dir, R"({"nodes": [{"mesh": {"material": "m"}}]})", {"field 'nodes[0].mesh': a mesh needs a 'file'"});
  try {
    loadSceneFile(dir.path("nothing.json"));
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), dir.path("nothing.json") + ": cannot open the scene file (it does not exist)");
  }
  EXPECT_THROW(loadSceneFile(dir.path()), Error);
}

TEST(SceneFileErrors, BadObjFilesNameSceneFieldAndLine) {
  TempDir dir;
  dir.write("bad.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 7\n");
  expectError(dir, R"({"nodes": [{"name": "x", "mesh": {"file": "bad.obj"}}]})",
              {"field 'nodes[0].mesh.file': ", "bad.obj:4: face index 7 is out of range (the file has 3 vertices)"});
}

TEST(SceneFileErrors, DuplicateNames) {
  TempDir dir;
  expectError(dir, R"({"nodes": [{"name": "a"}, {"name": "b", "children": [{"name": "a"}]}]})",
              {"field 'nodes[1].children[0].name': duplicate node name \"a\" (also used by nodes[0])"});
  expectError(dir, R"({"materials": {"red": {}, "blue": {}, "red": {"albedo": [1, 0, 0]}}})",
              {"field 'materials.red': the key appears twice in one object"});
  expectError(dir, R"({"nodes": [{"name": "a", "name": "b"}]})", {"field 'nodes[0].name': the key appears twice"});
}

TEST(SceneFileErrors, StructuralMistakes) {
  TempDir dir;
  expectError(dir, R"({"nodes": [{"transform": {}, "matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0]}]})",
              {"field 'nodes[0]': give either 'transform' or 'matrix'"});
  expectError(dir, R"({"nodes": [{"transform": {}, "animation": [{"frame": 0}]}]})",
              {"field 'nodes[0].animation': the animation replaces the node's transform"});
  expectError(dir, R"({"nodes": [{"deformation": {"kind": "wave"}}]})", {"field 'nodes[0].deformation': a deformation needs a 'mesh'"});
  expectError(dir, R"({"nodes": [{"animation": [{"frame": 3}, {"frame": 3}]}]})",
              {"field 'nodes[0].animation[1].frame': frames must increase"});
  expectError(dir, R"({"nodes": [{"animation": []}]})", {"field 'nodes[0].animation': an animation needs at least one keyframe"});
  expectError(dir, R"({"nodes": [{"animation": [{"translate": [1, 0, 0]}]}]})", {"field 'nodes[0].animation[0]': a keyframe needs a 'frame'"});
  expectError(dir, R"({"camera_keys": [{"frame": 2}, {"frame": 1}]})", {"field 'camera_keys[1].frame': frames must increase"});
  expectError(dir, R"({"nodes": [{"matrix": [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]}]})", {"field 'nodes[0].matrix': expected 12 numbers", "of 11 elements"});
  expectError(dir, R"({"nodes": [{"matrix": [1, 0, 0, 0, 2, 0, 0, 0, 0, 0, 1, 0]}]})", {"field 'nodes[0].matrix': the matrix is singular"});
  expectError(dir, R"({"nodes": [{"transform": {"scale": [1, 0, 1]}}]})", {"field 'nodes[0].transform.scale': a scale of 0"});
  expectError(dir, R"({"nodes": [{"transform": {"rotate": {"axis": [0, 0, 0], "degrees": 5}}}]})",
              {"field 'nodes[0].transform.rotate.axis': expected a non-zero direction"});
  expectError(dir, R"({"camera": {"eye": [1, 2, 3], "target": [1, 2, 3]}})", {"field 'camera': 'eye' and 'target' are the same point"});
  expectError(dir, R"({"camera": {"eye": [0, 5, 0], "target": [0, 0, 0]}})", {"field 'camera.up': is parallel to the view direction"});
  expectError(dir, R"({"lights": [{"type": "quad", "edge0": [1, 0, 0], "edge1": [2, 0, 0]}]})", {"field 'lights[0]': 'edge0' and 'edge1' span no area"});
  expectError(dir, R"({"materials": {"m": {"displacement": {"kind": "texture"}}}})",
              {"field 'materials.m.displacement': kind \"texture\" needs a 'texture'"});
  expectError(dir, R"({"materials": {"m": {"displacement": {"amplitude": 1}}}})", {"field 'materials.m.displacement': a displacement needs a 'kind'"});
}

TEST(SceneFileErrors, DeepNestingIsRefusedNotFollowed) {
  TempDir dir;
  const int depth = 100000;
  expectError(dir, "{\"nodes\": " + std::string(depth, '[') + std::string(depth, ']') + "}", {"nested deeper than 256 levels"});
  std::string chain = "{\"name\": \"n0\"}";
  for (int i = 1; i < 200; ++i) chain = fmt::format("{{\"name\": \"n{}\", \"children\": [{}]}}", i, chain);
  expectError(dir, "{\"nodes\": [" + chain + "]}", {"field 'nodes[0].children[0]", "nested deeper than 256 levels"});
  // 100 levels of nodes are fine.
  chain = "{\"name\": \"m0\"}";
  for (int i = 1; i < 100; ++i) chain = fmt::format("{{\"name\": \"m{}\", \"children\": [{}]}}", i, chain);
  EXPECT_EQ(loadError(dir, "{\"nodes\": [" + chain + "]}"), "");
}

TEST(SceneFileErrors, DamagedFilesNeverCrash) {
  // Every prefix of the Cornell box's file, and every value in it replaced by values of other
  // types and signs: each loads or throws razor::Error.
  TempDir dir;
  fs::copy(kScenes + "/cornell", dir.path("cornell"), fs::copy_options::recursive);
  std::ifstream in(kScenes + "/cornell/scene.json");
  std::stringstream text;
  text << in.rdbuf();
  const std::string original = text.str();
  const std::string file = dir.path("cornell/scene.json");
  int loaded = 0, refused = 0;
  auto attempt = [&](const std::string& json) {
    std::ofstream(file, std::ios::binary | std::ios::trunc) << json;
    try {
      loadSceneFile(file);
      ++loaded;
    } catch (const Error& e) {
      EXPECT_EQ(std::string(e.what()).rfind(file, 0), 0u) << e.what();
      ++refused;
    }
  };
  for (size_t n = 0; n < original.size(); n += 7) attempt(original.substr(0, n));
  using Json = nlohmann::ordered_json;
  const Json document = Json::parse(original);
  const Json replacements[] = {"x", -1, 0, 1e30, true, nullptr, Json::array(), Json::object()};
  const Json leaves = document.flatten();
  for (const auto& leaf : leaves.items())
    for (const Json& value : replacements) {
      Json mutated = document;
      mutated[Json::json_pointer(leaf.key())] = value;
      attempt(mutated.dump());
    }
  EXPECT_GT(refused, 100);
  EXPECT_GT(loaded, 0);
}

}  // namespace
}  // namespace razor
