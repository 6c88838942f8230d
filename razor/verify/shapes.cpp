#include "razor/verify/shapes.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <tuple>
#include <unordered_map>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "razor/core/error.h"
#include "razor/core/stats.h"
#include "razor/verify/case_tools.h"
#include "razor/scene/obj_reader.h"

namespace razor::verify {

Mesh uvSphere(int segments, int rings, float radius, const std::string& name) {
  std::vector<Vec3f> p;
  std::vector<std::vector<int>> faces;
  p.push_back({0, radius, 0});
  for (int i = 1; i < rings; ++i) {
    const double theta = M_PI * i / rings;
    for (int j = 0; j < segments; ++j) {
      const double phi = 2 * M_PI * j / segments;
      p.push_back(Vec3d(radius * std::sin(theta) * std::cos(phi), radius * std::cos(theta),
                        radius * std::sin(theta) * std::sin(phi)).toFloat());
    }
  }
  p.push_back({0, -radius, 0});
  const int south = int(p.size()) - 1;
  auto ring = [&](int i, int j) { return 1 + (i - 1) * segments + (j % segments); };
  // Seen from outside, increasing phi runs clockwise about +y: wind (j+1) before j.
  for (int j = 0; j < segments; ++j) faces.push_back({0, ring(1, j + 1), ring(1, j)});
  for (int i = 1; i + 1 < rings; ++i)
    for (int j = 0; j < segments; ++j) faces.push_back({ring(i, j), ring(i, j + 1), ring(i + 1, j + 1), ring(i + 1, j)});
  for (int j = 0; j < segments; ++j) faces.push_back({south, ring(rings - 1, j), ring(rings - 1, j + 1)});
  return meshFrom(name, std::move(p), std::move(faces));
}

Mesh boxMesh(Vec3f lo, Vec3f hi, const std::string& name) {
  std::vector<Vec3f> p;
  for (int i = 0; i < 8; ++i) p.push_back({(i & 1) ? hi.x : lo.x, (i & 2) ? hi.y : lo.y, (i & 4) ? hi.z : lo.z});
  // Corner i has x = bit 0, y = bit 1, z = bit 2; each face counter-clockwise seen from outside.
  return meshFrom(name, std::move(p),
                  {{0, 2, 3, 1}, {4, 5, 7, 6}, {0, 1, 5, 4}, {2, 6, 7, 3}, {0, 4, 6, 2}, {1, 3, 7, 5}});
}

Mesh planeMesh(int n, float size, const std::string& name) {
  std::vector<Vec3f> p;
  std::vector<std::vector<int>> faces;
  for (int j = 0; j <= n; ++j)
    for (int i = 0; i <= n; ++i) p.push_back({size * (float(i) / n - 0.5f), size * (float(j) / n - 0.5f), 0});
  for (int j = 0; j < n; ++j)
    for (int i = 0; i < n; ++i) {
      const int a = j * (n + 1) + i;
      faces.push_back({a, a + 1, a + n + 2, a + n + 1});
    }
  return meshFrom(name, std::move(p), std::move(faces));
}

Mesh fanMesh(int n, float radius, const std::string& name) {
  std::vector<Vec3f> p = {{0, 0, 0}};
  std::vector<std::vector<int>> faces;
  for (int k = 0; k < n; ++k) {
    const double a = 2 * M_PI * k / n;
    p.push_back(Vec3d(radius * std::cos(a), radius * std::sin(a), 0).toFloat());
  }
  for (int k = 0; k < n; ++k) faces.push_back({0, 1 + k, 1 + (k + 1) % n});
  return meshFrom(name, std::move(p), std::move(faces));
}

Mesh pyramidMesh(const std::string& name) {
  return meshFrom(name, {{-1, 0, -1}, {1, 0, -1}, {1, 0, 1}, {-1, 0, 1}, {0, 1.5f, 0}},
                  {{0, 1, 2, 3}, {0, 4, 1}, {1, 4, 2}, {2, 4, 3}, {3, 4, 0}});
}

Scene singleMeshScene(Mesh mesh, const Transform& toWorld) {
  Scene scene;
  scene.addMaterial(Material{});
  mesh.material = 0;
  scene.addNode(Scene::kRoot, mesh.name, toWorld, scene.addMesh(std::move(mesh)));
  scene.updateWorld();
  return scene;
}

// ---------------------------------------------------------------------------------------------
// Topology

std::optional<std::string> openEdgeProblem(const Mesh& mesh) {
  struct Use {
    int count = 0;
    int faces[2] = {-1, -1};
  };
  std::unordered_map<uint64_t, Use> edges;
  std::vector<uint64_t> order;  // first-seen order, so the message names the first bad edge
  size_t offset = 0;
  for (size_t f = 0; f < mesh.faceVertexCounts.size(); ++f) {
    const int n = mesh.faceVertexCounts[f];
    for (int k = 0; k < n; ++k) {
      const int a = mesh.faceVertexIndices[offset + k], b = mesh.faceVertexIndices[offset + (k + 1) % n];
      if (a == b) continue;  // a collapsed edge is no edge
      Use& use = edges[edgeKey(a, b)];
      if (use.count == 0) order.push_back(edgeKey(a, b));
      if (use.count < 2) use.faces[use.count] = int(f);
      ++use.count;
    }
    offset += n;
  }
  for (uint64_t key : order) {
    const Use& use = edges[key];
    if (use.count == 2) continue;
    const int a = int(key >> 32), b = int(key & 0xffffffffu);
    std::string faces = use.count == 1 ? fmt::format("face {}", use.faces[0] + 1)
                                       : fmt::format("faces {}, {} and {} more", use.faces[0] + 1, use.faces[1] + 1, use.count - 2);
    return fmt::format("the mesh is not closed: edge v{}-v{} (OBJ vertex numbers) is used by {} face{} ({}, "
                       "counting from 1); a closed mesh uses every edge exactly twice",
                       a + 1, b + 1, use.count, use.count == 1 ? "" : "s", faces);
  }
  return std::nullopt;
}

std::vector<int> outwardFaceSense(const Mesh& mesh) {
  if (auto problem = openEdgeProblem(mesh)) throw Error("mesh '{}': {}", mesh.name, *problem);
  const size_t faceCount = mesh.faceVertexCounts.size();
  std::vector<size_t> first(faceCount + 1, 0);
  for (size_t f = 0; f < faceCount; ++f) first[f + 1] = first[f] + mesh.faceVertexCounts[f];
  // Each undirected edge: the two (face, direction) uses; direction +1 when the face runs from
  // the lower vertex id to the higher.
  std::unordered_map<uint64_t, std::vector<std::pair<int, int>>> uses;
  for (size_t f = 0; f < faceCount; ++f) {
    const int n = mesh.faceVertexCounts[f];
    for (int k = 0; k < n; ++k) {
      const int a = mesh.faceVertexIndices[first[f] + k], b = mesh.faceVertexIndices[first[f] + (k + 1) % n];
      if (a != b) uses[edgeKey(a, b)].push_back({int(f), a < b ? 1 : -1});
    }
  }
  std::vector<int> sense(faceCount, 0);
  const std::vector<FanTriangle> fans = fanTriangles(mesh);
  std::vector<std::vector<int>> fansOfFace(faceCount);
  for (size_t t = 0; t < fans.size(); ++t) fansOfFace[fans[t].face].push_back(int(t));
  for (size_t root = 0; root < faceCount; ++root) {
    if (sense[root] != 0) continue;
    // Orient this connected part by a breadth-first walk, then by its enclosed volume.
    std::vector<int> part = {int(root)};
    sense[root] = 1;
    for (size_t q = 0; q < part.size(); ++q) {
      const int f = part[q];
      const int n = mesh.faceVertexCounts[f];
      for (int k = 0; k < n; ++k) {
        const int a = mesh.faceVertexIndices[first[f] + k], b = mesh.faceVertexIndices[first[f] + (k + 1) % n];
        if (a == b) continue;
        const auto& pair = uses[edgeKey(a, b)];
        const auto& mine = pair[0].first == f ? pair[0] : pair[1];
        const auto& other = pair[0].first == f ? pair[1] : pair[0];
        // Neighbours agree when they run the shared edge in opposite directions.
        const int wanted = -sense[f] * mine.second * other.second;
        if (sense[other.first] == 0) {
          sense[other.first] = wanted;
          part.push_back(other.first);
        } else if (sense[other.first] != wanted) {
          throw Error("mesh '{}': cannot be oriented (a Moebius-like strip): faces {} and {} disagree across edge v{}-v{}",
                      mesh.name, f + 1, other.first + 1, a + 1, b + 1);
        }
      }
    }
    double volume = 0;
    for (int f : part)
      for (int t : fansOfFace[f]) {
        const FanTriangle& tri = fans[t];
        const Vec3d a(mesh.positions[tri.v[0]]), b(mesh.positions[tri.v[1]]), c(mesh.positions[tri.v[2]]);
        volume += sense[f] * dot(a, cross(b, c)) / 6;
      }
    const Bounds3f& box = mesh.objectBounds;
    const double scale = length(Vec3d(box.diagonal()));
    if (!(std::abs(volume) > 1e-12 * scale * scale * scale))
      throw Error("mesh '{}': the closed part with face {} encloses no volume", mesh.name, root + 1);
    if (volume < 0)
      for (int f : part) sense[f] = -sense[f];
  }
  return sense;
}

Mesh orientedOutward(const Mesh& input) {
  const std::vector<int> sense = outwardFaceSense(input);
  Mesh mesh = input;
  size_t offset = 0;
  for (size_t f = 0; f < sense.size(); ++f) {
    const int n = mesh.faceVertexCounts[f];
    if (sense[f] < 0) {
      // (a, b, c, d) -> (a, d, c, b): the same first vertex, the other way round.
      std::reverse(mesh.faceVertexIndices.begin() + offset + 1, mesh.faceVertexIndices.begin() + offset + n);
      if (!mesh.faceUvIndices.empty())
        std::reverse(mesh.faceUvIndices.begin() + offset + 1, mesh.faceUvIndices.begin() + offset + n);
    }
    offset += n;
  }
  mesh.finalize();
  return mesh;
}

int orientationOf(const Transform& toWorld) { return linearDeterminant(toWorld) < 0 ? -1 : 1; }

std::vector<std::string> geometryWarnings(const Scene& scene) {
  std::vector<std::string> warnings;
  for (const SceneNode& node : scene.nodes) {
    if (node.mesh < 0) continue;
    bool finite = true;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 4; ++j) finite = finite && std::isfinite(node.world.m[i][j]);
    if (!finite) {
      warnings.push_back(fmt::format("node '{}': its world transform is not finite (a scale or translation "
                                     "overflowed single precision); its geometry cannot be traced",
                                     node.name));
      continue;
    }
    const Bounds3f& b = node.worldBounds;
    if (!b.empty() && !(isFinite(b.lower) && isFinite(b.upper)))
      warnings.push_back(fmt::format("node '{}': its world bounds are not finite ({} x {} x {}); the geometry "
                                     "overflows single precision in world space",
                                     node.name, b.diagonal().x, b.diagonal().y, b.diagonal().z));
  }
  for (const Mesh& m : scene.meshes)
    for (size_t i = 0; i < m.positions.size(); ++i)
      if (!isFinite(m.positions[i])) {
        warnings.push_back(fmt::format("mesh '{}': vertex {} is not finite after this frame's deformation", m.name, i));
        break;
      }
  return warnings;
}


// ---------------------------------------------------------------------------------------------
// Closed shapes

namespace {

// A torus of `major` x `minor` quads (radii 2 and 0.6), each minor ring turned by `twist` radians
// more than the last one around the major circle; wound outward.
Mesh twistedTorus(int major, int minor, double twist, const std::string& name) {
  std::vector<Vec3f> p;
  std::vector<std::vector<int>> faces;
  for (int i = 0; i < major; ++i) {
    const double u = 2 * M_PI * i / major;
    for (int j = 0; j < minor; ++j) {
      const double v = 2 * M_PI * j / minor + twist * i;
      const double r = 2 + 0.6 * std::cos(v);
      p.push_back(Vec3d(r * std::cos(u), 0.6 * std::sin(v), r * std::sin(u)).toFloat());
    }
  }
  auto at = [&](int i, int j) { return (i % major) * minor + (j % minor); };
  for (int i = 0; i < major; ++i)
    for (int j = 0; j < minor; ++j) faces.push_back({at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j)});
  Mesh m = meshFrom(name, std::move(p), std::move(faces));
  return orientedOutward(m);
}

// A prism over a regular n-gon (two n-sided caps and n quads).
Mesh prism(int n, const std::string& name) {
  std::vector<Vec3f> p;
  for (int z = 0; z < 2; ++z)
    for (int k = 0; k < n; ++k) {
      const double a = 2 * M_PI * k / n;
      p.push_back(Vec3d(std::cos(a), std::sin(a), z ? 0.7 : -0.7).toFloat());
    }
  std::vector<std::vector<int>> faces;
  std::vector<int> bottom, top;
  for (int k = 0; k < n; ++k) bottom.push_back(n - 1 - k), top.push_back(n + k);
  faces.push_back(bottom);
  faces.push_back(top);
  for (int k = 0; k < n; ++k) faces.push_back({k, (k + 1) % n, n + (k + 1) % n, n + k});
  return orientedOutward(meshFrom(name, std::move(p), std::move(faces)));
}

// Two concentric spheres in one mesh, both wound outward: inside the inner one the depth is 2.
Mesh nestedSpheres() {
  const Mesh outer = uvSphere(32, 16, 2), inner = uvSphere(24, 12, 1);
  std::vector<Vec3f> p = outer.restPositions;
  std::vector<std::vector<int>> faces;
  size_t offset = 0;
  for (int n : outer.faceVertexCounts) {
    faces.emplace_back(outer.faceVertexIndices.begin() + offset, outer.faceVertexIndices.begin() + offset + n);
    offset += n;
  }
  const int base = int(p.size());
  p.insert(p.end(), inner.restPositions.begin(), inner.restPositions.end());
  offset = 0;
  for (int n : inner.faceVertexCounts) {
    std::vector<int> f;
    for (int k = 0; k < n; ++k) f.push_back(base + inner.faceVertexIndices[offset + k]);
    faces.push_back(f);
    offset += n;
  }
  return meshFrom("nested_spheres", std::move(p), std::move(faces));
}

Mesh withCreases(Mesh m, SubdivisionScheme scheme, const std::vector<int>& pairs, float sharpness) {
  m.scheme = scheme;
  if (!pairs.empty()) {
    MeshTag crease;
    crease.name = "crease";
    crease.ints = pairs;
    crease.floats = {sharpness};
    m.tags.push_back(crease);
  }
  m.finalize();
  return m;
}

}  // namespace

std::vector<ClosedShape> closedShapes() {
  std::vector<ClosedShape> shapes;
  shapes.push_back({"sphere_pole64", uvSphere(64, 32, 2), 1});
  shapes.push_back({"box", boxMesh({-1, -1, -1}, {1, 1, 1}), 1});
  shapes.push_back({"thin_box_1e-2", boxMesh({-1, -1, -5e-3f}, {1, 1, 5e-3f}, "thin_box"), 1});
  shapes.push_back({"tiny_sphere_1e-4", uvSphere(32, 16, 1, "tiny_sphere"), 1e-4f});
  shapes.push_back({"nested_spheres", nestedSpheres(), 1});
  shapes.push_back({"heptagon_prism", prism(7, "heptagon_prism"), 1});
  shapes.push_back({"pyramid", pyramidMesh(), 1});
  // Catmull-Clark limit surfaces: a creased cube (four edges of its top, sharpness 2 and
  // infinitely sharp), and a twisted torus with one ring of creases.
  shapes.push_back({"cc_cube_creased", withCreases(boxMesh({-1, -1, -1}, {1, 1, 1}, "cc_cube_creased"),
                                                    SubdivisionScheme::CatmullClark, {2, 6, 6, 7, 7, 3, 3, 2}, 2), 1});
  shapes.push_back({"cc_cube_sharp", withCreases(boxMesh({-1, -1, -1}, {1, 1, 1}, "cc_cube_sharp"),
                                                  SubdivisionScheme::CatmullClark, {2, 6, 6, 7, 7, 3, 3, 2}, 10), 1});
  {
    Mesh torus = twistedTorus(16, 8, 0.15, "cc_twisted_torus_creased");
    std::vector<int> ring;
    for (int i = 0; i < 16; ++i) ring.push_back(i * 8), ring.push_back(((i + 1) % 16) * 8);
    shapes.push_back({"cc_twisted_torus_creased", withCreases(torus, SubdivisionScheme::CatmullClark, ring, 3), 1});
  }
  shapes.push_back({"cc_heptagon_prism", withCreases(prism(7, "cc_heptagon_prism"), SubdivisionScheme::CatmullClark, {}, 0), 1});
  shapes.push_back({"cc_sphere_pole64", withCreases(uvSphere(64, 32, 2, "cc_sphere_pole64"), SubdivisionScheme::CatmullClark, {}, 0), 1});
  return shapes;
}

std::vector<ClosedShape> corpusClosedShapes(const std::string& corpusDir, std::vector<std::string>* skipped) {
  namespace fs = std::filesystem;
  std::vector<fs::path> files;
  for (const char* sub : {"opensubdiv", "meshes"}) {
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(fs::path(corpusDir) / sub, ec))
      if (entry.path().extension() == ".obj") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  std::vector<ClosedShape> out;
  for (const fs::path& file : files) {
    const std::string name = file.parent_path().filename().string() + "/" + file.stem().string();
    try {
      const SubdivisionScheme scheme = corpusScheme(file);
      Mesh mesh = readObj(file.string(), scheme, file.stem().string());
      if (auto problem = openEdgeProblem(mesh)) {
        if (skipped) skipped->push_back(name + ": " + *problem);
        continue;
      }
      bool holes = false;
      for (const MeshTag& t : mesh.tags) holes = holes || t.name == "hole";
      if (holes && scheme == SubdivisionScheme::CatmullClark) {
        if (skipped) skipped->push_back(name + ": its limit surface has holes (`t hole` faces)");
        continue;
      }
      outwardFaceSense(mesh);  // throws when not orientable or enclosing no volume
      out.push_back({name, std::move(mesh), 1});
    } catch (const Error& e) {
      if (skipped) skipped->push_back(name + ": " + e.what());
    }
  }
  return out;
}

}  // namespace razor::verify
