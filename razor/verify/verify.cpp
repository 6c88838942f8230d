#include "razor/verify/verify.h"

#include <pmmintrin.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>
#include <xmmintrin.h>

#include <unistd.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <mutex>
#include <thread>
#include <tuple>
#include <unordered_map>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "razor/core/error.h"
#include "razor/core/rng.h"
#include "razor/core/stats.h"
#include "razor/render/camera.h"
#include "razor/render/renderer.h"
#include "razor/scene/obj_reader.h"
#include "razor/scene/scene_file.h"
#include "razor/shade/integrator.h"

namespace razor::verify {

namespace {

// ---------------------------------------------------------------------------------------------
// Small tools: double vectors, a seeded generator, a watchdog

struct Vec3d {
  double x = 0, y = 0, z = 0;
  Vec3d() = default;
  Vec3d(double x_, double y_, double z_) : x(x_), y(y_), z(z_) {}
  explicit Vec3d(Vec3f v) : x(v.x), y(v.y), z(v.z) {}
  Vec3d operator+(Vec3d b) const { return {x + b.x, y + b.y, z + b.z}; }
  Vec3d operator-(Vec3d b) const { return {x - b.x, y - b.y, z - b.z}; }
  Vec3d operator*(double s) const { return {x * s, y * s, z * s}; }
  Vec3f toFloat() const { return {float(x), float(y), float(z)}; }
};
double dot(Vec3d a, Vec3d b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
Vec3d cross(Vec3d a, Vec3d b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
double length(Vec3d a) { return std::sqrt(dot(a, a)); }

// Deterministic per stream: stream k of seed s gives the same numbers on every machine and for
// every thread count (each ray draws from its own stream).
class Rng {
 public:
  Rng(uint64_t seed, uint64_t stream) : state_(mix64(seed * 0x9e3779b97f4a7c15ULL ^ mix64(stream + 1))) {}
  uint64_t bits() { return mix64(state_ += 0x9e3779b97f4a7c15ULL); }
  double uniform() { return double(bits() >> 11) * 0x1p-53; }
  int below(int n) { return int(uniform() * n) % std::max(n, 1); }
  Vec3d sphere() {  // uniform direction
    const double z = 2 * uniform() - 1, phi = 2 * M_PI * uniform(), r = std::sqrt(std::max(0.0, 1 - z * z));
    return {r * std::cos(phi), r * std::sin(phi), z};
  }

 private:
  uint64_t state_;
};

// World position of an object-space point, in double, rounded once.
Vec3f transformPoint(const Transform& t, Vec3d p) {
  const auto& m = t.m;
  return Vec3d(m[0][0] * p.x + m[0][1] * p.y + m[0][2] * p.z + m[0][3],
               m[1][0] * p.x + m[1][1] * p.y + m[1][2] * p.z + m[1][3],
               m[2][0] * p.x + m[2][1] * p.y + m[2][2] * p.z + m[2][3]).toFloat();
}

double linearDeterminant(const Transform& t) {
  const auto& a = t.m;
  return double(a[0][0]) * (double(a[1][1]) * a[2][2] - double(a[1][2]) * a[2][1]) -
         double(a[0][1]) * (double(a[1][0]) * a[2][2] - double(a[1][2]) * a[2][0]) +
         double(a[0][2]) * (double(a[1][0]) * a[2][1] - double(a[1][1]) * a[2][0]);
}

// Runs `work` on its own thread and waits at most `seconds` for it. A hang ends the process
// (exit 124, with a message naming `what`): the stuck thread still uses the caller's data, so
// returning to the caller would leave it on freed memory.
void watchdog(double seconds, const char* what, std::function<void()> work) {
  struct Shared {
    std::mutex mutex;
    std::condition_variable done;
    bool finished = false;
  };
  auto shared = std::make_shared<Shared>();
  std::thread worker([shared, work = std::move(work)] {
    work();
    std::lock_guard<std::mutex> lock(shared->mutex);
    shared->finished = true;
    shared->done.notify_all();
  });
  std::unique_lock<std::mutex> lock(shared->mutex);
  if (!shared->done.wait_for(lock, std::chrono::duration<double>(seconds), [&] { return shared->finished; })) {
    std::fprintf(stderr, "razor verify: %s did not return within %.0f s (a hang); exiting\n", what, seconds);
    std::fflush(stderr);
    std::_Exit(124);
  }
  lock.unlock();
  worker.join();
}

// Flush-to-zero as the renderer's threads run; restored when the scope ends.
class FlushToZeroScope {
 public:
  FlushToZeroScope() : saved_(_mm_getcsr()) {
    _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
    _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
  }
  ~FlushToZeroScope() { _mm_setcsr(saved_); }

 private:
  unsigned saved_;
};

// Counts summed over rays traced in parallel.
template <typename PerRay>
RayCounts forEachRay(int rays, PerRay&& perRay) {
  tbb::combinable<RayCounts> sums;
  tbb::parallel_for(0, rays, [&](int i) { sums.local().add(perRay(i)); });
  RayCounts total;
  sums.combine_each([&](const RayCounts& c) { total.add(c); });
  return total;
}

bool sameT(float a, float b) { return std::abs(a - b) <= 1e-6f * std::max(std::abs(a), std::abs(b)); }

uint64_t edgeKey(int a, int b) { return (uint64_t(uint32_t(std::min(a, b))) << 32) | uint32_t(std::max(a, b)); }

// The fan triangles of every face (as Mesh::finalize fans them), with their face.
struct FanTriangle {
  int v[3];
  int face;
};
std::vector<FanTriangle> fanTriangles(const Mesh& mesh) {
  std::vector<FanTriangle> out;
  size_t offset = 0;
  for (size_t f = 0; f < mesh.faceVertexCounts.size(); ++f) {
    const int n = mesh.faceVertexCounts[f];
    const int* idx = &mesh.faceVertexIndices[offset];
    for (int k = 1; k + 1 < n; ++k) out.push_back({{idx[0], idx[k], idx[k + 1]}, int(f)});
    offset += n;
  }
  return out;
}

// Signed solid angle of triangle (a, b, c) seen from the origin (Van Oosterom and Strackee).
double solidAngle(Vec3d a, Vec3d b, Vec3d c) {
  const double la = length(a), lb = length(b), lc = length(c);
  const double numerator = dot(a, cross(b, c));
  const double denominator = la * lb * lc + dot(a, b) * lc + dot(a, c) * lb + dot(b, c) * la;
  return 2 * std::atan2(numerator, denominator);
}

// Squared distance from p to triangle t (Ericson, Real-Time Collision Detection, 5.1.5).
double distanceSquared(Vec3d p, const std::array<Vec3d, 3>& t) {
  const Vec3d a = t[0], b = t[1], c = t[2];
  const Vec3d ab = b - a, ac = c - a, ap = p - a;
  auto d2 = [&](Vec3d q) { return dot(p - q, p - q); };
  const double d1 = dot(ab, ap), d2v = dot(ac, ap);
  if (d1 <= 0 && d2v <= 0) return d2(a);
  const Vec3d bp = p - b;
  const double d3 = dot(ab, bp), d4 = dot(ac, bp);
  if (d3 >= 0 && d4 <= d3) return d2(b);
  const double vc = d1 * d4 - d3 * d2v;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return d2(a + ab * (d1 / (d1 - d3)));
  const Vec3d cp = p - c;
  const double d5 = dot(ab, cp), d6 = dot(ac, cp);
  if (d6 >= 0 && d5 <= d6) return d2(c);
  const double vb = d5 * d2v - d1 * d6;
  if (vb <= 0 && d2v >= 0 && d6 <= 0) return d2(a + ac * (d2v / (d2v - d6)));
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return d2(b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6))));
  const double denom = 1 / (va + vb + vc);
  return d2(a + ab * (vb * denom) + ac * (vc * denom));
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Counts and results

void RayCounts::add(const RayCounts& o) {
  rays += o.rays;
  misses += o.misses;
  doubleHits += o.doubleHits;
  windingErrors += o.windingErrors;
  occludedMisses += o.occludedMisses;
  wrongClosest += o.wrongClosest;
}

nlohmann::json RayCounts::toJson() const {
  return {{"rays", rays},
          {"misses", misses},
          {"double_hits", doubleHits},
          {"winding_errors", windingErrors},
          {"occluded_misses", occludedMisses},
          {"wrong_closest", wrongClosest}};
}

const char* statusName(Status s) {
  switch (s) {
    case Status::Pass: return "pass";
    case Status::Fail: return "FAIL";
    case Status::Skip: return "skip";
  }
  return "?";
}

nlohmann::json CaseResult::toJson() const {
  nlohmann::json j = {{"name", name}, {"description", description}, {"status", statusName(status)}};
  j.update(counts.toJson());
  j["nan_pixels"] = nanPixels;
  j["crashes"] = crashes;
  j["details"] = details;
  j["notes"] = notes;
  return j;
}

void CaseResult::fail(const std::string& why) {
  status = Status::Fail;
  notes.push_back("FAILED: " + why);
}

// ---------------------------------------------------------------------------------------------
// Geometry

namespace {

Mesh meshFrom(const std::string& name, std::vector<Vec3f> positions, std::vector<std::vector<int>> faces) {
  Mesh m;
  m.name = name;
  m.restPositions = std::move(positions);
  for (const auto& f : faces) {
    m.faceVertexCounts.push_back(int(f.size()));
    m.faceVertexIndices.insert(m.faceVertexIndices.end(), f.begin(), f.end());
  }
  m.finalize();
  return m;
}

}  // namespace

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

GridBuildSettings constantEdge(float edge) {
  GridBuildSettings s;
  s.edgeTarget = [edge](const Bounds3f&) { return edge; };
  s.displacement = false;
  return s;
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

std::vector<int> patchSenses(const Scene& scene, const std::vector<std::vector<int>>& faceSense) {
  std::vector<int> out;
  for (const SceneNode& node : scene.nodes) {
    if (node.mesh < 0) continue;
    const Mesh& mesh = scene.meshes[node.mesh];
    if (mesh.scheme != SubdivisionScheme::Bilinear)
      throw Error("mesh '{}': outward senses are known for bilinear patches only (one per cage face)", mesh.name);
    const double det = linearDeterminant(node.world);
    const int mirror = det < 0 ? -1 : 1;
    const std::vector<int>* senses = size_t(node.mesh) < faceSense.size() ? &faceSense[node.mesh] : nullptr;
    for (const QuadPatch& p : mesh.patches)
      out.push_back(senses && !senses->empty() ? (*senses)[p.face] * mirror : 0);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// Probing the engine

std::vector<Crossing> allCrossings(const GridKdTree& engine, const Ray& ray, const std::vector<int>* patchSense) {
  const GridStore& store = engine.grids();
  const Vec3f invDir = reciprocal(ray.direction);
  const WatertightRay wray(ray);
  std::vector<Crossing> out;
  std::vector<uint32_t> seen;  // a grid may sit in several leaves
  engine.tree().intersect(ray, invDir, [&](uint32_t g, float) {
    if (std::find(seen.begin(), seen.end(), g) != seen.end()) return kInfinity;
    seen.push_back(g);
    const Grid& grid = store.grids[g];
    const Vec3f* p = &store.positions[grid.firstVertex];
    const uint32_t row = grid.nu + 1;
    const int patch = patchSense && grid.basePatch < patchSense->size() ? (*patchSense)[grid.basePatch] : 0;
    for (int v = 0; v < grid.nv; ++v)
      for (int u = 0; u < grid.nu; ++u) {
        const uint32_t i00 = v * row + u;
        const Vec3f tri[2][3] = {{p[i00], p[i00 + 1], p[i00 + row + 1]}, {p[i00], p[i00 + row + 1], p[i00 + row]}};
        for (int k = 0; k < 2; ++k) {
          TriangleHit th;
          if (!intersectTriangle(wray, tri[k][0], tri[k][1], tri[k][2], ray.tMin, ray.tMax, &th)) continue;
          const Vec3f n = cross(tri[k][1] - tri[k][0], tri[k][2] - tri[k][0]);
          const float d = dot(n, ray.direction);
          const int sense = patch == 0 || d == 0 ? 0 : (d > 0 ? patch : -patch);
          out.push_back({th.t, g, uint16_t(u), uint16_t(v), uint8_t(k), sense});
        }
      }
    return kInfinity;  // never shrink the walk: every leaf along the ray
  });
  std::sort(out.begin(), out.end(), [](const Crossing& a, const Crossing& b) { return a.t < b.t; });
  return out;
}

int countDoubles(const std::vector<Crossing>& c) {
  // Crossings within 1e-6 of each other form a cluster; the surface crosses the ray there
  // |sum of senses| times (a fold that touches the ray gives +1 -1 +1, once). Without senses,
  // every extra crossing in a cluster counts.
  int doubles = 0;
  for (size_t i = 0; i < c.size();) {
    size_t j = i + 1;
    while (j < c.size() && sameT(c[j - 1].t, c[j].t)) ++j;
    if (j - i > 1) {
      int net = 0;
      bool known = true;
      for (size_t k = i; k < j; ++k) {
        net += c[k].sense;
        known = known && c[k].sense != 0;
      }
      doubles += known ? std::max(0, std::abs(net) - 1) : int(j - i) - 1;
    }
    i = j;
  }
  return doubles;
}

GridHit closestGridHit(const GridKdTree& engine, const Ray& ray) {
  const Vec3f invDir = reciprocal(ray.direction);
  const WatertightRay wray(ray);
  GridHit best;
  best.t = ray.tMax;
  engine.tree().intersect(ray, invDir, [&](uint32_t g, float tMax) {
    GridHit h = best;
    h.t = std::min(h.t, tMax);
    if (engine.grids().intersect(g, ray, wray, invDir, &h) && h.t < best.t) best = h;
    return best.valid() ? best.t : kInfinity;
  });
  return best;
}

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
// Points inside a closed mesh

namespace {

// Object-space points inside a closed, outward-oriented mesh.
//
// When the mesh is star-shaped from its vertex centroid c (every fan triangle's cone to c has a
// positive volume and c's winding number is 1, so the cones tile the inside exactly once), a
// point is drawn uniformly in a cone chosen by volume, at least 10% of the way from the face
// to c (so a non-planar bilinear face, which bulges off its flat triangles, does not put it
// outside). Otherwise points of the bounding box are drawn and kept where the cage's winding
// number (double precision, solid angles) is near 1.
class InsideSampler {
 public:
  InsideSampler(const Mesh& mesh, const std::vector<int>& faceSense) {
    for (const FanTriangle& t : fanTriangles(mesh)) {
      Vec3d v[3];
      for (int k = 0; k < 3; ++k) v[k] = Vec3d(mesh.positions[t.v[k]]);
      if (faceSense[t.face] < 0) std::swap(v[1], v[2]);
      if (length(cross(v[1] - v[0], v[2] - v[0])) == 0) continue;  // no area, no inside
      tris_.push_back({v[0], v[1], v[2]});
    }
    std::vector<char> used(mesh.positions.size(), 0);
    for (int i : mesh.faceVertexIndices) used[i] = 1;
    int n = 0;
    for (size_t i = 0; i < used.size(); ++i)
      if (used[i]) { centre_ = centre_ + Vec3d(mesh.positions[i]); ++n; }
    centre_ = centre_ * (1.0 / std::max(n, 1));
    lower_ = Vec3d(mesh.objectBounds.lower);
    upper_ = Vec3d(mesh.objectBounds.upper);
    const double diag = length(upper_ - lower_);
    margin_ = 1e-3 * diag;
    bool star = true;
    double total = 0;
    for (const auto& t : tris_) {
      const double volume = dot(t[0] - centre_, cross(t[1] - centre_, t[2] - centre_)) / 6;
      if (!(volume > 1e-9 * diag * diag * diag)) { star = false; break; }
      total += volume;
      cdf_.push_back(total);
    }
    star_ = star && std::abs(winding(centre_) - 1) < 1e-3;
    if (star_) {
      method_ = "star-shaped from the vertex centroid: uniform points in the cones (centroid, face), at least 10% "
                "of the way in from the face and 1e-3 of the diagonal from every face";
    } else {
      cdf_.clear();
      method_ = "not star-shaped from its centroid: bounding-box points kept where the cage's winding number "
                "(double precision) is within 0.25 of 1, 1e-3 of the diagonal from every face";
    }
  }

  const std::string& method() const { return method_; }
  bool starShaped() const { return star_; }

  // A point inside, or nullopt when 200 tries found none (the fallback's rejection sampling).
  std::optional<Vec3d> sample(Rng& rng) const {
    if (star_) {
      const double pick = rng.uniform() * cdf_.back();
      const size_t t = std::min(size_t(std::upper_bound(cdf_.begin(), cdf_.end(), pick) - cdf_.begin()), cdf_.size() - 1);
      // Uniform in the tetrahedron (c, a, b, d), then kept when c's weight is at least 0.1.
      for (int attempt = 0; attempt < 100; ++attempt) {
        double s = rng.uniform(), u = rng.uniform(), v = rng.uniform();
        if (s + u > 1) { s = 1 - s; u = 1 - u; }
        if (u + v > 1) { const double tmp = v; v = 1 - s - u; u = 1 - tmp; }
        else if (s + u + v > 1) { const double tmp = v; v = s + u + v - 1; s = 1 - u - tmp; }
        const double wc = 1 - s - u - v;
        if (wc < 0.1) continue;
        const auto& tri = tris_[t];
        const Vec3d p = centre_ * wc + tri[0] * s + tri[1] * u + tri[2] * v;
        if (clearOfSurface(p)) return p;
      }
      return std::nullopt;
    }
    for (int attempt = 0; attempt < 200; ++attempt) {
      const Vec3d p(lower_.x + (upper_.x - lower_.x) * rng.uniform(), lower_.y + (upper_.y - lower_.y) * rng.uniform(),
                    lower_.z + (upper_.z - lower_.z) * rng.uniform());
      if (std::abs(winding(p) - 1) < 0.25 && clearOfSurface(p)) return p;
    }
    return std::nullopt;
  }

  // A point within 1e-3 of the diagonal of the cage is, for single precision, on it: a ray from
  // there may start inside the error bound of the face it leaves through.
  bool clearOfSurface(Vec3d p) const {
    const double margin2 = margin_ * margin_;
    for (const auto& t : tris_)
      if (distanceSquared(p, t) < margin2) return false;
    return true;
  }

  // Generalized winding number of the cage about p.
  double winding(Vec3d p) const {
    double sum = 0;
    for (const auto& t : tris_) sum += solidAngle(t[0] - p, t[1] - p, t[2] - p);
    return sum / (4 * M_PI);
  }

 private:
  std::vector<std::array<Vec3d, 3>> tris_;
  std::vector<double> cdf_;
  Vec3d centre_, lower_, upper_;
  double margin_ = 0;
  bool star_ = false;
  std::string method_;
};

// Winding number of the engine's micro-triangles (world space, double) about p: the surface
// actually traced, without the float ray test.
double microWinding(const GridKdTree& engine, const std::vector<int>& patchSense, Vec3d p) {
  const GridStore& store = engine.grids();
  double sum = 0;
  for (const Grid& grid : store.grids) {
    const int sense = patchSense[grid.basePatch];
    const Vec3f* q = &store.positions[grid.firstVertex];
    const uint32_t row = grid.nu + 1;
    for (int v = 0; v < grid.nv; ++v)
      for (int u = 0; u < grid.nu; ++u) {
        const uint32_t i00 = v * row + u;
        const Vec3d a = Vec3d(q[i00]) - p, b = Vec3d(q[i00 + 1]) - p, c = Vec3d(q[i00 + row + 1]) - p, d = Vec3d(q[i00 + row]) - p;
        sum += sense * (solidAngle(a, b, c) + solidAngle(a, c, d));
      }
  }
  return sum / (4 * M_PI);
}

uint64_t microTriangleCount(const GridKdTree& engine) { return 2 * engine.grids().micropolygonCount(); }

// What one ray from inside a closed surface tells: the closest hit, the any-hit query and
// every crossing. `expected` is the signed crossing count (1 for one closed surface).
RayCounts probeFromInside(const GridKdTree& engine, const std::vector<int>& patchSense, const Ray& ray, int expected = 1,
                          bool doublesAreExpected = false) {
  RayCounts c;
  c.rays = 1;
  SurfaceHit hit;
  const bool found = engine.intersect(ray, {}, &hit);
  if (!found) c.misses = 1;
  if (!engine.occluded(ray, {})) c.occludedMisses = 1;
  const std::vector<Crossing> crossings = allCrossings(engine, ray, &patchSense);
  if (!doublesAreExpected && countDoubles(crossings) > 0) c.doubleHits = 1;
  int winding = 0;
  for (const Crossing& x : crossings) winding += x.sense;
  if (winding != expected) c.windingErrors = 1;
  if (found && (crossings.empty() || !sameT(hit.t, crossings.front().t) || !std::isfinite(hit.t) || !isFinite(hit.position)))
    c.wrongClosest = 1;
  return c;
}

enum class Aim { Random, Vertex, EdgeMidpoint };
constexpr const char* kAimNames[] = {"random_direction", "aimed_at_micro_vertex", "aimed_at_micro_edge_midpoint"};

// A point of the tessellation to aim at: a micro-vertex, or the midpoint of a micro-edge
// (cell borders and cell diagonals, where two triangles meet).
Vec3f aimPoint(const GridStore& store, Aim aim, Rng& rng) {
  const Grid& grid = store.grids[rng.below(int(store.grids.size()))];
  const Vec3f* p = &store.positions[grid.firstVertex];
  const int row = grid.nu + 1;
  if (aim == Aim::Vertex) return p[rng.below(row) + row * rng.below(grid.nv + 1)];
  const int u = rng.below(grid.nu), v = rng.below(grid.nv);
  const Vec3f a = p[v * row + u];
  const int which = rng.below(3);  // the cell's bottom edge, left edge or diagonal
  const Vec3f b = which == 0 ? p[v * row + u + 1] : which == 1 ? p[(v + 1) * row + u] : p[(v + 1) * row + u + 1];
  return (a + b) * 0.5f;
}

struct InsideExperiment {
  RayCounts byAim[3];
  uint64_t pointsRejected = 0;  // drawn but not confirmed inside by the micro-triangle winding
  uint64_t pointsConfirmed = 0;
  uint64_t noPoint = 0;
  RayCounts total() const {
    RayCounts t;
    for (const RayCounts& c : byAim) t.add(c);
    return t;
  }
};

// Rays from inside the single closed mesh of `scene` (node 1), built into `engine`.
InsideExperiment shootFromInside(const Scene& scene, const GridKdTree& engine, const std::vector<int>& faceSense, int rays,
                                 uint64_t seed, bool doublesAreExpected = false, int expectedWinding = 1) {
  const SceneNode& node = scene.nodes[1];
  const Mesh& mesh = scene.meshes[node.mesh];
  const InsideSampler sampler(mesh, faceSense);
  std::vector<std::vector<int>> perMesh(scene.meshes.size());
  for (size_t m = 0; m < scene.meshes.size(); ++m) perMesh[m] = faceSense;  // the same mesh (duplicates)
  const std::vector<int> patchSense = patchSenses(scene, perMesh);
  // Confirm insideness against the traced micro-triangles while that stays affordable.
  const uint64_t tris = std::max<uint64_t>(1, microTriangleCount(engine));
  const int confirmEvery = int(std::max<uint64_t>(1, uint64_t(rays) * tris / uint64_t(2e8) + 1));
  InsideExperiment ex;
  std::atomic<uint64_t> rejected{0}, confirmed{0}, noPoint{0};
  for (int aim = 0; aim < 3; ++aim) {
    const int count = rays / 3 + (aim < rays % 3 ? 1 : 0);
    ex.byAim[aim] = forEachRay(count, [&](int i) {
      RayCounts none;
      Rng rng(seed, uint64_t(aim) << 40 | uint64_t(i));
      const std::optional<Vec3d> p = sampler.sample(rng);
      if (!p) { ++noPoint; return none; }
      const Vec3f origin = transformPoint(node.world, *p);
      if (!isFinite(origin)) { ++noPoint; return none; }
      if (i % confirmEvery == 0) {
        if (std::abs(microWinding(engine, patchSense, Vec3d(origin)) - expectedWinding) > 0.5) { ++rejected; return none; }
        ++confirmed;
      }
      Ray ray;
      ray.origin = origin;
      if (aim == int(Aim::Random)) ray.direction = rng.sphere().toFloat();
      else ray.direction = aimPoint(engine.grids(), Aim(aim), rng) - origin;
      if (!(length(ray.direction) > 0)) return none;
      return probeFromInside(engine, patchSense, ray, expectedWinding, doublesAreExpected);
    });
  }
  ex.pointsRejected = rejected;
  ex.pointsConfirmed = confirmed;
  ex.noPoint = noPoint;
  return ex;
}

nlohmann::json experimentJson(const InsideExperiment& ex) {
  nlohmann::json j;
  for (int a = 0; a < 3; ++a) j[kAimNames[a]] = ex.byAim[a].toJson();
  j["inside_points_confirmed_by_micro_winding"] = ex.pointsConfirmed;
  j["inside_points_rejected_by_micro_winding"] = ex.pointsRejected;
  j["inside_points_not_found"] = ex.noPoint;
  return j;
}

}  // namespace

WatertightResult verifyWatertight(const Mesh& input, const WatertightOptions& options) {
  if (!(options.scale > 0) || !std::isfinite(options.scale)) throw Error("--scale {} must be a positive finite number", options.scale);
  if (!isFinite(options.offset)) throw Error("--offset must be finite");
  if (options.rays < 1) throw Error("--rays {} must be at least 1", options.rays);
  const std::vector<int> faceSense = outwardFaceSense(input);
  // The cage as a bilinear mesh: the inside points and the face orientation are the cage's.
  Mesh cage = input;
  cage.scheme = SubdivisionScheme::Bilinear;
  Scene scene = singleMeshScene(cage, Transform::translate(options.offset) * Transform::scale(Vec3f(options.scale)));
  const Bounds3f world = scene.bounds();
  const float diagonal = length(world.diagonal());
  WatertightResult out;
  out.edge = options.edge > 0 ? options.edge : diagonal / 16;
  if (!(out.edge > 0) || !std::isfinite(out.edge)) throw Error("the mesh has no extent to tessellate (bounding box diagonal {})", diagonal);
  GridKdTree engine;
  engine.build(scene, constantEdge(out.edge));
  out.grids = engine.buildStats().grids;
  out.micropolygons = engine.buildStats().micropolygons;
  const InsideSampler sampler(scene.meshes[0], faceSense);
  out.insideMethod = sampler.method();
  const InsideExperiment ex = shootFromInside(scene, engine, faceSense, options.rays, options.seed);
  CaseResult& r = out.result;
  r.name = "watertight";
  r.description = fmt::format("rays from inside '{}' (scale {}, offset {},{},{}, edge {})", input.name, options.scale,
                              options.offset.x, options.offset.y, options.offset.z, out.edge);
  r.counts = ex.total();
  r.details = experimentJson(ex);
  r.details["edge"] = out.edge;
  r.details["grids"] = out.grids;
  r.details["micropolygons"] = out.micropolygons;
  r.details["inside_method"] = out.insideMethod;
  if (ex.noPoint > uint64_t(options.rays) / 2)
    throw Error("mesh '{}': no point inside it could be found for most rays ({} of {}); {}", input.name, ex.noPoint,
                options.rays, out.insideMethod);
  if (!r.counts.clean()) r.fail(fmt::format("{} misses, {} double hits, {} winding errors", r.counts.misses,
                                            r.counts.doubleHits, r.counts.windingErrors));
  return out;
}

// ---------------------------------------------------------------------------------------------
// Hard cases

namespace {

// A ray that passes exactly through `target`: direction (a/8, b/8, -1), origin target - 4 d,
// all exact in binary for the dyadic coordinates the cases use.
Ray exactRayThrough(Vec3f target, int a, int b, float sign = 1) {
  Ray r;
  r.direction = Vec3f(a / 8.f, b / 8.f, -1.f) * sign;
  r.origin = target - r.direction * 4.f;
  return r;
}

// Runs the exact and near-exact ray sets through every interior lattice point of `engine`:
// exactly one crossing each, the closest hit and the any-hit query agree.
RayCounts throughLatticePoints(const GridKdTree& engine, const std::vector<Vec3f>& targets, int rays, uint64_t seed,
                               RayCounts* nearExact) {
  static const int dirs[][2] = {{0, 0}, {1, 0}, {0, 1}, {1, 1}, {-3, 2}, {5, -7}, {2, 2}, {-1, -4}, {7, 7}};
  const int perTarget = int(std::size(dirs)) * 2;
  const int exactRays = std::min<int>(rays, int(targets.size()) * perTarget);
  auto check = [&](const Ray& ray) {
    RayCounts c;
    c.rays = 1;
    SurfaceHit hit;
    const bool found = engine.intersect(ray, {}, &hit);
    const std::vector<Crossing> x = allCrossings(engine, ray);
    if (!found) c.misses = 1;
    if (x.size() > 1) c.doubleHits = 1;
    if (x.size() != 1) c.windingErrors = 1;
    if (!engine.occluded(ray, {})) c.occludedMisses = 1;
    if (found && (x.empty() || hit.t != x.front().t)) c.wrongClosest = 1;
    return c;
  };
  RayCounts exact = forEachRay(exactRays, [&](int i) {
    // Spread the exact rays over all targets, with every direction, from above and below.
    const size_t t = size_t(i / perTarget) * std::max<size_t>(1, targets.size() * perTarget / std::max(exactRays, 1));
    const int k = i % perTarget;
    return check(exactRayThrough(targets[std::min(t, targets.size() - 1)], dirs[k / 2][0], dirs[k / 2][1], k % 2 ? -1.f : 1.f));
  });
  *nearExact = forEachRay(rays, [&](int i) {
    // From a random point 3 units away, aimed at the target in single precision.
    Rng rng(seed, uint64_t(i));
    const Vec3f target = targets[rng.below(int(targets.size()))];
    // Steeper than the cone fan's flanks, so the ray crosses the surface once.
    const double phi = 2 * M_PI * rng.uniform(), tilt = 0.6 * rng.uniform();
    const Vec3d d(std::sin(tilt) * std::cos(phi), std::sin(tilt) * std::sin(phi), (i % 2 ? 1 : -1) * std::cos(tilt));
    Ray ray;
    ray.origin = target + (d * 3).toFloat();
    ray.direction = target - ray.origin;
    return check(ray);
  });
  return exact;
}

// Interior lattice points of every grid and the midpoints of their micro-edges and diagonals,
// keeping those `interior` accepts (the surface's border is no shared edge).
std::vector<Vec3f> latticeTargets(const GridStore& store, const std::function<bool(Vec3f)>& interior) {
  std::vector<Vec3f> out;
  for (const Grid& g : store.grids) {
    const Vec3f* p = &store.positions[g.firstVertex];
    const int row = g.nu + 1;
    for (int v = 0; v <= g.nv; ++v)
      for (int u = 0; u <= g.nu; ++u) {
        const Vec3f a = p[v * row + u];
        out.push_back(a);
        if (u < g.nu) out.push_back((a + p[v * row + u + 1]) * 0.5f);
        if (v < g.nv) out.push_back((a + p[(v + 1) * row + u]) * 0.5f);
        if (u < g.nu && v < g.nv) out.push_back((a + p[(v + 1) * row + u + 1]) * 0.5f);
      }
  }
  std::sort(out.begin(), out.end(), [](Vec3f a, Vec3f b) { return std::tie(a.x, a.y, a.z) < std::tie(b.x, b.y, b.z); });
  out.erase(std::unique(out.begin(), out.end()), out.end());
  out.erase(std::remove_if(out.begin(), out.end(), [&](Vec3f p) { return !interior(p); }), out.end());
  return out;
}

// A fan of triangles with dyadic coordinates: rim vertices on the square [-1, 1]^2 every 1/2,
// the centre at height `apex` (0: a flat fan; 0.5: a cone).
Mesh dyadicFan(float apex) {
  std::vector<Vec3f> p = {{0, 0, apex}};
  const Vec3f corners[4] = {{-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}};
  for (int side = 0; side < 4; ++side)
    for (int k = 0; k < 4; ++k) p.push_back(corners[side] + (corners[(side + 1) % 4] - corners[side]) * (k / 4.f));
  std::vector<std::vector<int>> faces;
  for (int k = 0; k < 16; ++k) faces.push_back({0, 1 + k, 1 + (k + 1) % 16});
  return meshFrom(apex == 0 ? "flat_fan" : "cone_fan", std::move(p), std::move(faces));
}

}  // namespace

CaseResult caseSharedVerticesAndEdges(int rays) {
  CaseResult r;
  r.name = "shared_vertices_and_edges";
  r.description = "rays exactly through shared vertices, edges and cell diagonals of fans and grids, through the full "
                  "engine: exactly one crossing each";
  struct Setup {
    const char* name;
    Mesh mesh;
    float edge;
    std::function<bool(Vec3f)> interior;
  };
  auto insideSquare = [](float half) {
    return [half](Vec3f p) { return std::abs(p.x) < half && std::abs(p.y) < half; };
  };
  // A point of a fan lies strictly inside the rim's square (the rim is the border).
  std::vector<Setup> setups;
  setups.push_back({"flat_fan_16", dyadicFan(0), 8.f, insideSquare(1)});
  setups.push_back({"cone_fan_16", dyadicFan(0.5f), 8.f, insideSquare(1)});
  setups.push_back({"cone_fan_16_tessellated", dyadicFan(0.5f), 1 / 8.f, insideSquare(1)});
  setups.push_back({"plane_4x4_quads_rate_8", planeMesh(4, 4), 1 / 8.f, insideSquare(2)});
  setups.push_back({"plane_3x3_quads_rate_32_multi_grid", planeMesh(3, 3), 1 / 32.f, insideSquare(1.5f)});
  RayCounts nearTotal;
  for (Setup& s : setups) {
    Scene scene = singleMeshScene(s.mesh);
    GridKdTree engine;
    engine.build(scene, constantEdge(s.edge));
    const std::vector<Vec3f> targets = latticeTargets(engine.grids(), s.interior);
    RayCounts nearExact;
    const RayCounts exact = throughLatticePoints(engine, targets, rays, 17, &nearExact);
    r.details[s.name] = {{"targets", targets.size()},
                         {"grids", engine.buildStats().grids},
                         {"exact_rays", exact.toJson()},
                         {"near_exact_rays", nearExact.toJson()}};
    r.counts.add(exact);
    nearTotal.add(nearExact);
  }
  r.counts.add(nearTotal);
  if (!r.counts.clean()) r.fail("a ray through a shared vertex or edge did not find exactly one crossing");
  return r;
}

CaseResult caseGrazingBox(int rays) {
  CaseResult r;
  r.name = "grazing_box";
  r.description = "rays grazing the faces of a closed box [-1,1]^3 from just inside, rays from inside aimed exactly at "
                  "its edges and corners, rays lying in a face's plane";
  Mesh box = boxMesh({-1, -1, -1}, {1, 1, 1});
  const std::vector<int> faceSense = outwardFaceSense(box);
  Scene scene = singleMeshScene(box);
  const std::vector<int> patchSense = patchSenses(scene, {faceSense});
  for (float edge : {4.f, 0.25f}) {
    GridKdTree engine;
    engine.build(scene, constantEdge(edge));
    const std::string tag = fmt::format("edge_{}", edge);
    // (a) Below a face at depth h, parallel to it or rising into it at a slope. Within the
    // rounding of the face (h of a few gamma(7), the integrator's own offset) the engine's
    // conservative t bound may reject the face's hit, and the ray then leaves the box unseen:
    // measured per depth. Judged: depths from 64 gamma(7) on, and every ray running parallel
    // to the face or away from it.
    const float slopes[] = {0.f, 1e-7f, -1e-7f, 1e-4f, -1e-4f, 1e-2f, -1e-2f, 0.1f};
    const float depths[] = {0x1p-24f, gamma(7), 8 * gamma(7), 64 * gamma(7)};
    RayCounts grazing;
    nlohmann::json byDepth;
    for (float h : depths) {
      std::atomic<uint64_t> leaksRising{0};
      const RayCounts c = forEachRay(rays / int(std::size(depths)), [&](int i) {
        Rng rng(3, uint64_t(i));
        const int axis = rng.below(3), side = rng.below(2);
        Vec3f o(float(2 * rng.uniform() - 1) * 0.999f, float(2 * rng.uniform() - 1) * 0.999f, float(2 * rng.uniform() - 1) * 0.999f);
        o[axis] = side ? 1 - h : -1 + h;
        const double phi = 2 * M_PI * rng.uniform();
        Vec3f d(0.f);
        d[(axis + 1) % 3] = float(std::cos(phi));
        d[(axis + 2) % 3] = float(std::sin(phi));
        const float slope = slopes[i % std::size(slopes)];
        d[axis] = slope * (side ? 1 : -1);
        Ray ray{o, d};
        RayCounts k = probeFromInside(engine, patchSense, ray);
        if (slope > 0 && h < 64 * gamma(7) && k.misses) {
          ++leaksRising;
          return RayCounts{1, 0, k.doubleHits, 0, 0, k.wrongClosest};  // measured, not judged
        }
        return k;
      });
      byDepth[fmt::format("depth_{:.3g}", h)] = {{"rays", c.toJson()}, {"rising_rays_leaked_not_judged", leaksRising.load()}};
      grazing.add(c);
    }
    // (b) From inside, exactly at the box's edges and corners.
    const RayCounts atEdges = forEachRay(rays, [&](int i) {
      Rng rng(4, uint64_t(i));
      Vec3f target;
      for (int a = 0; a < 3; ++a) target[a] = rng.below(2) ? 1.f : -1.f;
      if (i % 2) target[rng.below(3)] = float(2 * rng.uniform() - 1);  // on an edge, else a corner
      const Vec3f o((float(rng.uniform()) - 0.5f), (float(rng.uniform()) - 0.5f), (float(rng.uniform()) - 0.5f));
      Ray ray{o, target - o};
      return probeFromInside(engine, patchSense, ray);
    });
    // (c) In a face's plane: from on the face, and from outside along it. The ray touches the
    // box without entering it; what counts is no double crossing and no crash.
    RayCounts inPlane = forEachRay(rays, [&](int i) {
      Rng rng(5, uint64_t(i));
      RayCounts c;
      c.rays = 1;
      const int axis = rng.below(3);
      Vec3f o(float(2 * rng.uniform() - 1), float(2 * rng.uniform() - 1), float(2 * rng.uniform() - 1));
      o[axis] = rng.below(2) ? 1.f : -1.f;
      Vec3f d(0.f);
      const double phi = 2 * M_PI * rng.uniform();
      d[(axis + 1) % 3] = float(std::cos(phi));
      d[(axis + 2) % 3] = float(std::sin(phi));
      if (i % 2) o = o - d * 3.f;  // from outside, along the face
      Ray ray{o, d};
      SurfaceHit hit;
      if (engine.intersect(ray, {}, &hit) && (!std::isfinite(hit.t) || !isFinite(hit.position))) c.wrongClosest = 1;
      if (countDoubles(allCrossings(engine, ray, &patchSense)) > 0) c.doubleHits = 1;
      return c;
    });
    r.details[tag] = {{"grazing_from_inside", grazing.toJson()},
                      {"grazing_by_depth", byDepth},
                      {"inside_at_edges_and_corners", atEdges.toJson()},
                      {"in_face_plane", inPlane.toJson()}};
    r.counts.add(grazing);
    r.counts.add(atEdges);
    r.counts.add(inPlane);
  }
  r.notes.push_back("rays starting within ~10 gamma(7) of a face and rising into it can pass through it: the "
                    "triangle test's conservative t bound rejects the hit (counted per depth in details)");
  if (!r.counts.clean()) r.fail("a grazing ray missed the closed box or crossed it twice");
  return r;
}

CaseResult caseScale(const std::string& name, float scale, Vec3f offset, int rays) {
  CaseResult r;
  r.name = name;
  r.description = fmt::format("UV sphere (radius 2, 64 x 32) at scale {} and offset ({}, {}, {}): rays from inside, and "
                              "rays spawned off its outside (convex: none may be blocked) and into it (none may stop "
                              "on the surface it leaves)",
                              scale, offset.x, offset.y, offset.z);
  Mesh sphere = uvSphere(64, 32, 2);
  const std::vector<int> faceSense = outwardFaceSense(sphere);
  Scene scene = singleMeshScene(sphere, Transform::translate(offset) * Transform::scale(Vec3f(scale)));
  GridKdTree engine;
  const float edge = 2 * scale * 0.05f;  // a few micropolygons per cage quad
  engine.build(scene, constantEdge(edge));
  const InsideExperiment ex = shootFromInside(scene, engine, faceSense, rays, 11);
  r.counts = ex.total();
  r.details["inside"] = experimentJson(ex);
  r.details["micropolygons"] = engine.buildStats().micropolygons;
  r.details["inside_rays"] = ex.total().toJson();

  // Spawned rays: hit the outside, leave by offsetRayOrigin as the integrator does. A spawned
  // ray that meets the micro-triangle it leaves is a self-intersection (the error-bound offset
  // exists to rule that out). Where micropolygons span only a few ulps of their coordinates,
  // rounding folds the tessellated surface, and a ray may meet a neighbouring micro-triangle:
  // measured, and judged only where the micro-edge spans at least 1024 ulps.
  const std::vector<int> patchSense = patchSenses(scene, {faceSense});
  std::atomic<uint64_t> spawned{0}, selfOut{0}, neighbourOut{0}, neighbourOutGrazing{0}, selfIn{0}, missesIn{0},
      primaryMisses{0}, primaryNotEntering{0};
  const Vec3f centre = offset;
  const float radius = 2 * scale;
  const float coordinate = maxComponent(abs(offset)) + radius;
  const double edgeUlps = edge / (coordinate * 0x1p-23);
  const bool foldsPossible = edgeUlps < 1024;
  auto sameTriangle = [](const GridHit& a, const GridHit& b) {
    return a.grid == b.grid && a.cellU == b.cellU && a.cellV == b.cellV && a.triangle == b.triangle;
  };
  forEachRay(rays, [&](int i) {
    Rng rng(12, uint64_t(i));
    Ray primary;
    primary.origin = centre + (rng.sphere() * (4.0 * radius)).toFloat();
    primary.direction = centre + (rng.sphere() * (0.9 * radius * rng.uniform())).toFloat() - primary.origin;
    SurfaceHit hit;
    if (!engine.intersect(primary, {}, &hit)) { ++primaryMisses; return RayCounts{}; }
    const GridHit where = closestGridHit(engine, primary);
    // The closest hit must be where the ray enters (else the front was lost or is folded).
    const std::vector<Crossing> x = allCrossings(engine, primary, &patchSense);
    if (x.empty() || x.front().sense != -1 || x.front().t != hit.t) { ++primaryNotEntering; return RayCounts{}; }
    Vec3f ng = dot(hit.geometricNormal, primary.direction) > 0 ? -hit.geometricNormal : hit.geometricNormal;
    // Outward: uniform over the hemisphere of the hit triangle's normal.
    Vec3d w = rng.sphere();
    if (dot(w, Vec3d(ng)) < 0) w = w * -1.0;
    Ray out;
    out.direction = w.toFloat();
    out.origin = offsetRayOrigin(hit.position, hit.positionError, ng, out.direction);
    ++spawned;
    const GridHit blocker = closestGridHit(engine, out);
    if (blocker.valid()) {
      if (sameTriangle(blocker, where)) ++selfOut;
      else {
        ++neighbourOut;
        if (dot(out.direction, ng) < 0.05f) ++neighbourOutGrazing;
      }
    }
    // Inward: the ray must cross the sphere to its far side, not stop where it starts.
    Ray in;
    in.direction = ((centre - hit.position) + (rng.sphere() * (0.5 * radius)).toFloat()) * (1 / radius);
    in.origin = offsetRayOrigin(hit.position, hit.positionError, ng, in.direction);
    const GridHit far = closestGridHit(engine, in);
    if (!far.valid()) ++missesIn;
    else if (sameTriangle(far, where) || far.t * length(in.direction) < 0.01f * radius) ++selfIn;
    return RayCounts{};
  });
  r.details["micro_edge_in_ulps_of_the_coordinates"] = edgeUlps;
  r.details["spawned_outward"] = spawned.load();
  r.details["spawned_outward_self_hits"] = selfOut.load();
  r.details["spawned_outward_blocked_by_a_neighbour"] = neighbourOut.load();
  r.details["spawned_outward_blocked_by_a_neighbour_grazing_cos_below_0.05"] = neighbourOutGrazing.load();
  r.details["spawned_inward_self_hits"] = selfIn.load();
  r.details["spawned_inward_misses"] = missesIn.load();
  r.details["primary_misses_from_outside"] = primaryMisses.load();
  r.details["primary_hits_not_entering"] = primaryNotEntering.load();
  r.counts.misses += missesIn + primaryMisses;
  r.counts.rays += 3 * uint64_t(rays);
  if (!r.counts.clean()) r.fail("rays from inside missed or crossed twice, or spawned rays missed the sphere");
  if (selfOut > 0 || selfIn > 0)
    r.fail(fmt::format("spawned rays hit the micro-triangle they leave: {} outward, {} inward", selfOut.load(), selfIn.load()));
  if (foldsPossible) {
    if (neighbourOut > 0 || primaryNotEntering > 0)
      r.notes.push_back(fmt::format("micro-edges span only {:.1f} ulps here: rounding folds the surface; {} spawned rays "
                                    "met a neighbouring micro-triangle ({} grazing) and {} rays from outside first met a "
                                    "fold (measured, not judged)",
                                    edgeUlps, neighbourOut.load(), neighbourOutGrazing.load(), primaryNotEntering.load()));
  } else {
    if (primaryNotEntering > 0)
      r.fail(fmt::format("{} rays from outside did not stop where they enter", primaryNotEntering.load()));
    if (neighbourOut > 0)
      r.fail(fmt::format("{} spawned rays were blocked by the convex sphere ({} grazing)", neighbourOut.load(),
                         neighbourOutGrazing.load()));
  }
  return r;
}

CaseResult caseTinyMicropolygons(int rays) {
  CaseResult r;
  r.name = "tiny_micropolygons";
  r.description = "a 100 x 100 plane of 1e-4 micropolygons hit at each triangle's centroid along the axis from 1, 1e3 and "
                  "1e6 away (the grid, cell and triangle must match), and obliquely from 1e-2 to 1 away (must match the "
                  "cell the single-precision ray really crosses)";
  const int n = 100;
  const float cell = 1e-4f;
  Scene scene = singleMeshScene(planeMesh(n, n * cell));
  GridKdTree engine;
  engine.build(scene, constantEdge(1.f));  // one cell per quad, one grid per quad
  const GridStore& store = engine.grids();
  // (a) Axis-aligned: the ray's line is exact, so the centroid's own triangle must answer.
  RayCounts axis;
  for (float distanceAway : {1.f, 1e3f, 1e6f}) {
    const RayCounts c = forEachRay(int(store.grids.size()) * 4, [&](int i) {
      RayCounts k;
      k.rays = 1;
      const uint32_t g = uint32_t(i / 4);
      const int tri = i % 2;
      const Vec3f* p = &store.positions[store.grids[g].firstVertex];
      // One cell per grid, rows of two: p[0] = 00, p[1] = 10, p[2] = 01, p[3] = 11.
      const Vec3f tri0[3] = {p[0], p[1], p[3]}, tri1[3] = {p[0], p[3], p[2]};
      const Vec3f* t = tri == 0 ? tri0 : tri1;
      const Vec3f centroid = (t[0] + t[1] + t[2]) / 3.f;
      Ray ray;
      const float sign = (i / 2) % 2 ? 1.f : -1.f;  // from above and from below
      ray.origin = Vec3f(centroid.x, centroid.y, sign * distanceAway);
      ray.direction = Vec3f(0, 0, -sign);
      const GridHit hit = closestGridHit(engine, ray);
      if (!hit.valid()) k.misses = 1;
      else if (hit.grid != g || hit.cellU != 0 || hit.cellV != 0 || hit.triangle != tri) k.wrongClosest = 1;
      return k;
    });
    r.details[fmt::format("axis_from_{}", distanceAway)] = c.toJson();
    axis.add(c);
  }
  r.counts.add(axis);
  // (b) Oblique: the expected cell is where the float ray crosses z = 0, computed in double;
  // rays whose crossing lies within the ray's own rounding of a cell border are not judged.
  for (float distanceAway : {1e-2f, 1e-1f, 1.f}) {
    std::atomic<uint64_t> ambiguous{0}, offPlane{0};
    const RayCounts c = forEachRay(rays, [&](int i) {
      RayCounts k;
      Rng rng(21, uint64_t(i));
      const uint32_t g = uint32_t(rng.below(int(store.grids.size())));
      const Vec3f* p = &store.positions[store.grids[g].firstVertex];
      const Vec3f centroid = (p[0] + p[1] + p[3]) / 3.f;
      Vec3d d = rng.sphere();
      if (std::abs(d.z) < 0.3) d.z = d.z < 0 ? -0.3 : 0.3;
      Ray ray;
      ray.origin = centroid + (d * distanceAway).toFloat();
      ray.direction = centroid - ray.origin;
      const Vec3d o(ray.origin), dir(ray.direction);
      const double t = -o.z / dir.z;
      const double x = o.x + t * dir.x, y = o.y + t * dir.y;
      const double half = n * cell / 2.0;
      const double gx = (x + half) / cell, gy = (y + half) / cell;
      // The float ray test errs by a few ulps of the origin's coordinates, in plane units.
      const double slack = 16 * distanceAway * 0x1p-24 / cell;
      const double fx = gx - std::floor(gx), fy = gy - std::floor(gy);
      if (std::min({fx, 1 - fx, fy, 1 - fy, std::abs(fx - fy)}) < slack) { ++ambiguous; return k; }
      k.rays = 1;
      const GridHit hit = closestGridHit(engine, ray);
      if (gx < 0 || gy < 0 || gx >= n || gy >= n) {
        ++offPlane;
        if (hit.valid()) k.wrongClosest = 1;
        return k;
      }
      const uint32_t expectedGrid = uint32_t(int(gy) * n + int(gx));
      const int expectedTri = fx >= fy ? 0 : 1;
      if (!hit.valid()) k.misses = 1;
      else if (hit.grid != expectedGrid || hit.triangle != expectedTri) k.wrongClosest = 1;
      return k;
    });
    r.details[fmt::format("oblique_from_{}", distanceAway)] = c.toJson();
    r.details[fmt::format("oblique_from_{}_not_judged_ambiguous", distanceAway)] = ambiguous.load();
    r.details[fmt::format("oblique_from_{}_off_plane", distanceAway)] = offPlane.load();
    r.counts.add(c);
  }
  r.notes.push_back("oblique rays from far away cannot resolve 1e-4 micropolygons in single precision (from 1e6 the "
                    "ray's own rounding is ~0.06): from 1e3 and 1e6 only axis-aligned rays, whose lines are exact");
  if (!r.counts.clean()) r.fail("a tiny micropolygon was missed or another one answered");
  return r;
}

namespace {

// Random rays through the scene's bounds: every query must return, every hit be finite and in
// range. Returns the rays that broke that (as wrongClosest).
RayCounts sanityRays(const GridKdTree& engine, const Bounds3f& box, int rays, uint64_t seed) {
  return forEachRay(rays, [&](int i) {
    RayCounts c;
    c.rays = 1;
    Rng rng(seed, uint64_t(i));
    const Vec3f lo = box.lower, span = box.diagonal();
    const Vec3f o = lo + Vec3f(float(rng.uniform()) * span.x, float(rng.uniform()) * span.y, float(rng.uniform()) * span.z) * 1.5f -
                    span * 0.25f;
    Ray ray{o, rng.sphere().toFloat()};
    SurfaceHit hit;
    if (engine.intersect(ray, {}, &hit)) {
      const bool sane = std::isfinite(hit.t) && hit.t > ray.tMin && hit.t <= ray.tMax && isFinite(hit.position) &&
                        isFinite(hit.geometricNormal) && isFinite(hit.shadingNormal) &&
                        std::abs(length(hit.geometricNormal) - 1) < 1e-3f;
      if (!sane) c.wrongClosest = 1;
    }
    engine.occluded(ray, {});
    return c;
  });
}

}  // namespace

CaseResult caseDegeneratePatches(int rays) {
  CaseResult r;
  r.name = "degenerate_patches";
  r.description = "collapsed edges, zero-area quads, triangles as bilinear patches, coincident vertices, bow-ties, "
                  "denormal and 1e30-sized patches: build, trace and render without a crash or a non-finite hit";
  std::vector<Vec3f> p;
  std::vector<std::vector<int>> faces;
  auto add = [&](std::initializer_list<Vec3f> vs) {
    const int base = int(p.size());
    std::vector<int> f;
    for (Vec3f v : vs) { p.push_back(v); f.push_back(base + int(f.size())); }
    return f;
  };
  faces.push_back(add({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}));  // a sound quad for reference
  { auto f = add({{2, 0, 0}, {3, 0, 0}, {3, 1, 0}}); faces.push_back({f[0], f[1], f[2], f[2]}); }  // collapsed edge (index)
  faces.push_back(add({{4, 0, 0}, {5, 0, 0}, {5, 0, 0}, {4, 1, 0}}));  // collapsed edge (coincident positions)
  faces.push_back(add({{6, 0, 0}, {7, 0, 0}, {8, 0, 0}, {9, 0, 0}}));  // zero area: collinear
  faces.push_back(add({{10, 0, 0}, {10, 0, 0}, {10, 0, 0}, {10, 0, 0}}));  // zero area: one point
  faces.push_back(add({{0, 2, 0}, {1, 2, 0}, {0.5f, 3, 0}}));  // a triangle (a bilinear patch with p2 == p3)
  faces.push_back(add({{2, 2, 0}, {3, 3, 0}, {3, 2, 0}, {2, 3, 0}}));  // a bow-tie
  faces.push_back(add({{4, 2, 0}, {5, 2, 1}, {4, 3, 1}, {5, 3, 0}}));  // a twisted (non-planar) bow-tie
  faces.push_back(add({{1e-40f, 0, 1}, {2e-40f, 0, 1}, {2e-40f, 1e-40f, 1}, {1e-40f, 1e-40f, 1}}));  // denormal extent
  // Coincident vertices: two quads meeting along an edge made of distinct but equal vertices.
  faces.push_back(add({{0, 5, 0}, {1, 5, 0}, {1, 6, 0}, {0, 6, 0}}));
  faces.push_back(add({{1, 5, 0}, {2, 5, 0}, {2, 6, 0}, {1, 6, 0}}));
  Mesh mesh = meshFrom("degenerate", std::move(p), std::move(faces));
  try {
    // Huge patches: 1e30 across, and one whose edge length overflows (3e38 - -3e38). Their
    // rates are capped (planar.h: kMaxEdgeRate), so this costs one big build.
    {
      Scene huge = singleMeshScene(meshFrom("huge", {{-1e30f, -1e30f, 5}, {1e30f, -1e30f, 5}, {1e30f, 1e30f, 5}, {-1e30f, 1e30f, 5},
                                                     {-3e38f, 0, 6}, {3e38f, 0, 6}, {3e38f, 1, 6}, {-3e38f, 1, 6}},
                                             {{0, 1, 2, 3}, {4, 5, 6, 7}}));
      Stopwatch clock;
      GridKdTree engine;
      engine.build(huge, constantEdge(1e28f));
      const RayCounts c = sanityRays(engine, Bounds3f({-1, -1, -1}, {11, 7, 7}), rays, 32);
      r.details["huge_patches"] = {{"rays", c.toJson()}, {"micropolygons", engine.buildStats().micropolygons},
                                   {"build_seconds", clock.seconds()}};
      r.counts.add(c);
    }
    Scene scene = singleMeshScene(mesh);
    for (float edge : {1.f, 0.1f, 0.01f}) {
      GridKdTree engine;
      engine.build(scene, constantEdge(edge));
      const RayCounts c = sanityRays(engine, Bounds3f({-1, -1, -1}, {11, 7, 7}), rays, 31);
      r.details[fmt::format("edge_{}", edge)] = {{"rays", c.toJson()}, {"micropolygons", engine.buildStats().micropolygons}};
      r.counts.add(c);
    }
    // Through the coincident-vertex seam: rays exactly through it find the surface once.
    GridKdTree engine;
    engine.build(scene, constantEdge(0.125f));
    RayCounts seam = forEachRay(64, [&](int i) {
      RayCounts c;
      c.rays = 1;
      const Ray ray = exactRayThrough({1, 5 + (i + 1) / 66.f, 0}, (i % 5) - 2, (i % 3) - 1);
      const size_t crossings = allCrossings(engine, ray).size();
      SurfaceHit hit;
      if (!engine.intersect(ray, {}, &hit)) c.misses = 1;
      if (crossings > 1) c.doubleHits = 1;
      return c;
    });
    r.details["coincident_vertex_seam"] = seam.toJson();
    r.counts.add(seam);
    // And the renderer over all of it.
    scene.quadLights.push_back({{-2, -2, 20}, {0, 14, 0}, {14, 0, 0}, Vec3f(5.f)});
    scene.camera.eye = {5, 3, 15};
    scene.camera.target = {5, 3, 0};
    scene.film = {32, 32, 1};
    RenderOptions options;
    options.threads = 2;
    Renderer renderer(scene, options);
    const FrameResult frame = renderer.render(0);
    r.nanPixels = frame.stats.nanPixels;
  } catch (const std::exception& e) {
    ++r.crashes;
    r.fail(std::string("threw: ") + e.what());
  }
  r.notes.push_back("the collapsed-edge case with a repeated index passes Mesh::finalize, which accepts it");
  if (!r.counts.clean()) r.fail("a degenerate patch gave a non-finite or out-of-range hit, or the seam leaked");
  if (r.nanPixels > 0) r.fail(fmt::format("{} NaN pixels", r.nanPixels));
  return r;
}

CaseResult caseDuplicatedGeometry(int rays) {
  CaseResult r;
  r.name = "duplicated_geometry";
  r.description = "a closed sphere instanced twice at the same place and a third copy shifted by 1e-6: builds, rays from "
                  "inside never miss, and the closest hit is the single sphere's";
  Mesh sphere = uvSphere(32, 16, 1);
  const std::vector<int> faceSense = outwardFaceSense(sphere);
  Scene single = singleMeshScene(sphere);
  Scene scene = singleMeshScene(sphere);
  scene.addNode(Scene::kRoot, "copy", {}, 0);
  scene.addNode(Scene::kRoot, "shifted", Transform::translate({1e-6f, 0, 0}), 0);
  scene.updateWorld();
  GridKdTree reference, engine;
  reference.build(single, constantEdge(0.05f));
  Stopwatch clock;
  engine.build(scene, constantEdge(0.05f));
  r.details["build_seconds"] = clock.seconds();
  r.details["micropolygons"] = engine.buildStats().micropolygons;
  const std::vector<int> patchSense = patchSenses(scene, {faceSense});
  const InsideSampler sampler(single.meshes[0], faceSense);
  std::atomic<uint64_t> coincident{0};
  r.counts = forEachRay(rays, [&](int i) {
    Rng rng(41, uint64_t(i));
    RayCounts c;
    const std::optional<Vec3d> p = sampler.sample(rng);
    if (!p) return c;
    Ray ray{p->toFloat(), rng.sphere().toFloat()};
    c = probeFromInside(engine, patchSense, ray, 3, true);
    if (countDoubles(allCrossings(engine, ray, &patchSense)) > 0) ++coincident;
    SurfaceHit a, b;
    const bool fa = reference.intersect(ray, {}, &a), fb = engine.intersect(ray, {}, &b);
    if (fa != fb || (fa && b.t > a.t)) c.wrongClosest = 1;
    return c;
  });
  r.details["rays_with_coincident_crossings"] = coincident.load();
  r.notes.push_back("coincident crossings are expected here (the surfaces are duplicated), so they are reported, not failed");
  if (!r.counts.clean()) r.fail("duplicated geometry lost a hit or changed the closest one");
  return r;
}

CaseResult caseNanInfRays(int rays) {
  CaseResult r;
  r.name = "nan_inf_rays";
  r.description = "NaN, infinite, zero, denormal and huge values in ray origins, directions, tMin and tMax: "
                  "intersect() and occluded() return (watchdog), any hit they report is finite and in range, and "
                  "a batch of them is not much slower than ordinary rays";
  Scene scene = singleMeshScene(uvSphere(32, 16, 1));
  scene.addNode(Scene::kRoot, "box", Transform::translate({3, 0, 0}), scene.addMesh(boxMesh({-1, -1, -1}, {1, 1, 1})));
  scene.updateWorld();
  GridKdTree engine;
  engine.build(scene, constantEdge(0.1f));
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = kInfinity;
  const float specials[] = {nan, inf, -inf, 0.f, -0.f, 1e-40f, 1e38f, -1e38f, 1.f, -0.5f};
  const int nSpecial = int(std::size(specials));
  std::vector<Ray> bad;
  for (int i = 0; i < std::max(rays, 20000); ++i) {
    Rng rng(51, uint64_t(i));
    Ray ray;
    ray.origin = Vec3f(float(rng.uniform() * 4 - 2), float(rng.uniform() * 4 - 2), float(rng.uniform() * 4 - 2));
    ray.direction = rng.sphere().toFloat();
    // Replace one to three of the eight values by a special one.
    const int replaced = 1 + rng.below(3);
    for (int k = 0; k < replaced; ++k) {
      const float v = specials[rng.below(nSpecial)];
      const int slot = rng.below(8);
      if (slot < 3) ray.origin[slot] = v;
      else if (slot < 6) ray.direction[slot - 3] = v;
      else if (slot == 6) ray.tMin = v;
      else ray.tMax = v;
    }
    bad.push_back(ray);
  }
  bad.push_back({Vec3f(0.f), Vec3f(0.f)});  // a zero direction from inside
  std::vector<Ray> good;
  for (int i = 0; i < int(bad.size()); ++i) {
    Rng rng(52, uint64_t(i));
    good.push_back({Vec3f(float(rng.uniform() * 4 - 2), float(rng.uniform() * 4 - 2), float(rng.uniform() * 4 - 2)),
                    rng.sphere().toFloat()});
  }
  std::atomic<uint64_t> insane{0}, hits{0};
  double badSeconds = 0, goodSeconds = 0;
  auto batch = [&](const std::vector<Ray>& set, bool check, double* seconds) {
    Stopwatch clock;
    for (const Ray& ray : set) {
      SurfaceHit hit;
      if (engine.intersect(ray, {}, &hit)) {
        ++hits;
        if (check && !(std::isfinite(hit.t) && isFinite(hit.position) && !(hit.t <= ray.tMin) && !(hit.t > ray.tMax))) ++insane;
      }
      engine.occluded(ray, {});
    }
    *seconds = clock.seconds();
  };
  watchdog(60, "a query with a NaN or Inf ray", [&] { batch(bad, true, &badSeconds); });
  hits = 0;
  double best[2] = {1e30, 1e30};
  for (int round = 0; round < 3; ++round) {  // warm, best of three
    batch(good, false, &goodSeconds);
    batch(bad, true, &badSeconds);
    best[0] = std::min(best[0], goodSeconds);
    best[1] = std::min(best[1], badSeconds);
  }
  goodSeconds = best[0];
  badSeconds = best[1];
  r.counts.rays = bad.size();
  r.counts.wrongClosest = insane;
  r.details["queries"] = bad.size() * 2;
  r.details["seconds_bad_batch"] = badSeconds;
  r.details["seconds_ordinary_batch"] = goodSeconds;
  r.details["slowdown"] = goodSeconds > 0 ? badSeconds / goodSeconds : 0;
  if (insane > 0) r.fail(fmt::format("{} hits with non-finite or out-of-range t or position", insane.load()));
  if (badSeconds > 2.5 * goodSeconds)
    r.notes.push_back(fmt::format("the NaN/Inf batch took {:.1f}x the time of as many ordinary rays (Embree's bound: "
                                  "2.5x; measured, not judged): a NaN ray passes every box test and tests whole grids",
                                  badSeconds / goodSeconds));
  return r;
}

namespace {

Scene litSphereScene(float scale, int segments) {
  Scene scene = singleMeshScene(uvSphere(segments, segments / 2, 1), Transform::scale(Vec3f(scale)));
  scene.materials[0].albedo = Vec3f(0.5f);
  // A large light above, facing down (cross(edge0, edge1) = -y).
  scene.quadLights.push_back({Vec3f(-2, 3, -2) * scale, Vec3f(4, 0, 0) * scale, Vec3f(0, 0, 4) * scale, Vec3f(4.f)});
  scene.camera.eye = Vec3f(0, 1.5f, 4) * scale;
  scene.camera.target = Vec3f(0.f);
  scene.camera.fovYDegrees = 40;
  scene.film = {48, 48, 4};
  scene.settings.shadowRays = 16;
  scene.settings.aoRays = 4;
  scene.settings.background = Vec3f(0.2f);  // a sky: ambient occlusion rays too
  scene.updateWorld();
  return scene;
}

// Counts occluded() answers; optionally answers "free" always (the unoccluded estimate).
class CountingAccelerator final : public Accelerator {
 public:
  CountingAccelerator(const Accelerator& inner, bool neverOccluded) : inner_(inner), never_(neverOccluded) {}
  bool intersect(const Ray& ray, const RayDifferential& diff, SurfaceHit* hit) const override {
    return inner_.intersect(ray, diff, hit);
  }
  bool occluded(const Ray& ray, const RayDifferential& diff) const override {
    calls_.fetch_add(1, std::memory_order_relaxed);
    if (never_) return false;
    const bool blocked = inner_.occluded(ray, diff);
    if (blocked) {
      blocked_.fetch_add(1, std::memory_order_relaxed);
      ++threadBlocked;
    }
    return blocked;
  }
  uint64_t calls() const { return calls_; }
  uint64_t blocked() const { return blocked_; }
  static thread_local uint64_t threadBlocked;

 private:
  const Accelerator& inner_;
  bool never_;
  mutable std::atomic<uint64_t> calls_{0}, blocked_{0};
};
thread_local uint64_t CountingAccelerator::threadBlocked = 0;

// The frame as razor::Renderer renders it (the same sample keys, strata and shading), over any
// accelerator; `blockedPixels` counts pixels with a blocked occlusion query.
Image renderWith(const Scene& scene, const Accelerator& accel, const ResolvedSettings& s, uint64_t seed, int frame,
                 uint64_t* blockedPixels) {
  const PinholeCamera camera(scene.camera, s.width, s.height);
  ShadingSettings shading;
  shading.shadowRaysPerLight = s.shadowRays;
  shading.aoRays = s.aoRays;
  shading.maxDepth = scene.settings.maxDepth;
  const Integrator integrator(scene, accel, s.effects, shading);
  Image image(s.width, s.height);
  const int spp = s.samplesPerPixel;
  int strataX = int(std::sqrt(float(spp)));
  while (spp % strataX) --strataX;
  const int strataY = spp / strataX;
  const uint64_t frameSeed = mix64(seed * 0x9e3779b97f4a7c15ULL + uint64_t(frame));
  std::atomic<uint64_t> blocked{0};
  tbb::parallel_for(0, s.height, [&](int y) {
    FlushToZeroScope ftz;
    ThreadCounters counters;
    for (int x = 0; x < s.width; ++x) {
      const uint64_t before = CountingAccelerator::threadBlocked;
      Vec3f sum(0.f);
      const uint32_t pixelIndex = uint32_t(y) * uint32_t(s.width) + uint32_t(x);
      for (int k = 0; k < spp; ++k) {
        SampleStream stream(pixelIndex, uint32_t(k), frameSeed);
        const float jx = stream.next(), jy = stream.next();
        float fx, fy;
        Stratified2D::sample(k, strataX, strataY, jx, jy, &fx, &fy);
        Ray ray;
        RayDifferential diff;
        camera.generate(x + fx, y + fy, &ray, &diff);
        sum += integrator.radiance(ray, diff, stream, counters);
      }
      image.at(x, y) = sum / float(spp);
      if (CountingAccelerator::threadBlocked != before) ++blocked;
    }
  });
  if (blockedPixels) *blockedPixels = blocked;
  return image;
}

// The renderer's own build settings for this camera (renderer.cpp: micropolygonPixels times the
// pixel width nearest the region).
GridBuildSettings cameraEdge(const Scene& scene, const ResolvedSettings& s) {
  GridBuildSettings build;
  auto camera = std::make_shared<PinholeCamera>(scene.camera, s.width, s.height);
  const float mp = s.micropolygonPixels;
  build.edgeTarget = [camera, mp](const Bounds3f& region) { return mp * camera->pixelWidthNear(region); };
  build.displacement = s.effects.displacement;
  return build;
}

}  // namespace

CaseResult caseShadowAcne(float scale) {
  CaseResult r;
  r.name = fmt::format("shadow_acne_scale_{}", scale);
  r.description = fmt::format("a convex UV sphere (48 x 24 quads) under a large quad light and a sky at scale {}: no "
                              "shadow or ambient-occlusion ray may be blocked, and razor::Renderer's image must equal the "
                              "unoccluded estimate with the same samples",
                              scale);
  try {
    Scene scene = litSphereScene(scale, 48);
    RenderOptions options;
    options.threads = 2;
    Renderer renderer(scene, options);
    const FrameResult frame = renderer.render(0);  // animates the scene to frame 0
    const ResolvedSettings& s = renderer.settings();
    GridKdTree engine;
    engine.build(scene, cameraEdge(scene, s));
    CountingAccelerator counting(engine, false), unoccluded(engine, true);
    uint64_t blockedPixels = 0;
    const Image traced = renderWith(scene, counting, s, options.seed, 0, &blockedPixels);
    const Image unblocked = renderWith(scene, unoccluded, s, options.seed, 0, nullptr);
    uint64_t differing = 0, rendererDiffering = 0, lit = 0;
    for (size_t i = 0; i < unblocked.pixels.size(); ++i) {
      if (maxComponent(unblocked.pixels[i]) > 0) ++lit;
      if (traced.pixels[i] != unblocked.pixels[i]) ++differing;
      const Vec3f d = abs(frame.image.pixels[i] - unblocked.pixels[i]);
      if (maxComponent(d) > 1e-5f * std::max(1e-30f, maxComponent(unblocked.pixels[i]))) ++rendererDiffering;
    }
    r.nanPixels = frame.stats.nanPixels;
    r.counts.rays = counting.calls();
    r.details["occlusion_rays"] = counting.calls();
    r.details["occlusion_rays_blocked"] = counting.blocked();
    r.details["pixels"] = unblocked.pixels.size();
    r.details["lit_pixels"] = lit;
    r.details["self_shadowed_pixels"] = blockedPixels;
    r.details["pixels_differing_from_unoccluded"] = differing;
    r.details["renderer_pixels_differing_from_unoccluded"] = rendererDiffering;
    r.details["micropolygons"] = engine.buildStats().micropolygons;
    if (counting.blocked() > 0)
      r.fail(fmt::format("{} occlusion rays blocked by the convex sphere itself ({} pixels)", counting.blocked(), blockedPixels));
    if (rendererDiffering > 0)
      r.fail(fmt::format("razor::Renderer differs from the unoccluded estimate in {} pixels", rendererDiffering));
    if (r.nanPixels > 0) r.fail(fmt::format("{} NaN pixels", r.nanPixels));
  } catch (const std::exception& e) {
    ++r.crashes;
    r.fail(std::string("threw: ") + e.what());
  }
  return r;
}

CaseResult caseLightLeak(float scale) {
  CaseResult r;
  r.name = fmt::format("light_leak_scale_{}", scale);
  r.description = fmt::format("a plane under a 1 x 1 quad light with a 4 x 4 blocker between them, at scale {}: every "
                              "shadow ray from the viewed plane must be blocked and the image black",
                              scale);
  try {
    Scene scene;
    scene.addMaterial(Material{});
    auto quad = [&](const char* name, float half, float z) {
      Mesh m;
      m.name = name;
      m.restPositions = {Vec3f(-half, -half, z) * scale, Vec3f(half, -half, z) * scale, Vec3f(half, half, z) * scale,
                         Vec3f(-half, half, z) * scale};
      m.faceVertexCounts = {4};
      m.faceVertexIndices = {0, 1, 2, 3};
      scene.addNode(Scene::kRoot, name, {}, scene.addMesh(std::move(m)));
    };
    quad("plane", 20, 0);
    quad("blocker", 2, 0.5f);
    scene.quadLights.push_back({Vec3f(-0.5f, -0.5f, 1) * scale, Vec3f(0, 1, 0) * scale, Vec3f(1, 0, 0) * scale, Vec3f(10.f)});
    scene.camera.eye = Vec3f(0, 0, 0.25f) * scale;
    scene.camera.target = Vec3f(0.f);
    scene.camera.up = {0, 1, 0};
    scene.camera.fovYDegrees = 30;
    scene.film = {32, 32, 4};
    scene.settings.shadowRays = 16;
    scene.updateWorld();
    RenderOptions options;
    options.threads = 2;
    Renderer renderer(scene, options);
    const FrameResult frame = renderer.render(0);
    GridKdTree engine;
    engine.build(scene, cameraEdge(scene, renderer.settings()));
    CountingAccelerator counting(engine, false);
    uint64_t pixelsWithBlocked = 0;
    const Image traced = renderWith(scene, counting, renderer.settings(), options.seed, 0, &pixelsWithBlocked);
    uint64_t litPixels = 0, rendererLit = 0;
    for (size_t i = 0; i < traced.pixels.size(); ++i) {
      litPixels += maxComponent(traced.pixels[i]) > 0;
      rendererLit += maxComponent(frame.image.pixels[i]) > 0;
    }
    const uint64_t leaks = counting.calls() - counting.blocked();
    r.counts.rays = counting.calls();
    r.counts.occludedMisses = leaks;
    r.nanPixels = frame.stats.nanPixels;
    r.details["shadow_rays"] = counting.calls();
    r.details["shadow_rays_leaked"] = leaks;
    r.details["lit_pixels"] = litPixels;
    r.details["renderer_lit_pixels"] = rendererLit;
    r.details["pixels"] = traced.pixels.size();
    if (leaks > 0 || rendererLit > 0)
      r.fail(fmt::format("{} of {} shadow rays passed the blocker; {} lit pixels ({} in razor::Renderer)", leaks,
                         counting.calls(), litPixels, rendererLit));
  } catch (const std::exception& e) {
    ++r.crashes;
    r.fail(std::string("threw: ") + e.what());
  }
  return r;
}

CaseResult caseNanInfGeometry() {
  CaseResult r;
  r.name = "nan_inf_geometry";
  r.description = "a NaN or overflowing vertex in an OBJ is refused by the loader; a node whose transform overflows "
                  "(scale 1e30 under scale 1e30) builds, renders without a NaN pixel or a change to the rest of the "
                  "image, and is reported by geometryWarnings()";
  // The loader.
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / fmt::format("razor-verify-{}", ::getpid());
  std::filesystem::create_directories(dir);
  int refused = 0;
  const char* objs[] = {"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "v 1e39 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
                        "v inf 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "v 0 0 0\nv 1 0 -nan\nv 0 1 0\nf 1 2 3\n"};
  for (size_t k = 0; k < std::size(objs); ++k) {
    const std::string path = (dir / fmt::format("bad{}.obj", k)).string();
    std::ofstream(path) << objs[k];
    try {
      readObj(path, SubdivisionScheme::Bilinear, "bad");
    } catch (const Error& e) {
      if (std::string(e.what()).find(path) != std::string::npos) ++refused;
    } catch (const std::exception&) {
      ++r.crashes;
    }
  }
  std::filesystem::remove_all(dir);
  r.details["bad_objs"] = std::size(objs);
  r.details["bad_objs_refused_with_path"] = refused;
  if (refused != int(std::size(objs))) r.fail("the OBJ reader accepted a non-finite vertex (or its message lacks the path)");
  // The same through the scene file: nested scales of 1e30 are each finite, so the loader takes
  // them; the warning must then come from geometryWarnings().
  try {
    const std::filesystem::path sceneDir = std::filesystem::temp_directory_path() / fmt::format("razor-verify-scene-{}", ::getpid());
    std::filesystem::create_directories(sceneDir);
    std::ofstream(sceneDir / "box.obj") << "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nf 1 2 3 4\n";
    std::ofstream(sceneDir / "scene.json")
        << R"({"materials": {"m": {"type": "diffuse"}}, "nodes": [{"name": "a", "transform": {"scale": 1e30}, )"
        << R"("children": [{"name": "b", "transform": {"scale": 1e30}, "mesh": {"file": "box.obj", "material": "m"}}]}]})";
    try {
      const Scene loaded = loadSceneFile((sceneDir / "scene.json").string());
      const std::vector<std::string> warnings = geometryWarnings(loaded);
      r.details["scene_file_overflow"] = warnings.empty() ? "loaded, no warning" : "loaded, warned";
      if (warnings.empty()) r.fail("a scene file with scale 1e30 under 1e30 loaded without a geometry warning");
    } catch (const Error& e) {
      r.details["scene_file_overflow"] = std::string("refused: ") + e.what();
    }
    std::filesystem::remove_all(sceneDir);
  } catch (const std::exception& e) {
    ++r.crashes;
    r.fail(std::string("scene file check threw: ") + e.what());
  }
  // The overflowing transform.
  try {
    Scene clean = litSphereScene(1, 24);
    Scene scene = litSphereScene(1, 24);
    const int big = scene.addNode(Scene::kRoot, "scale_1e30", Transform::scale(Vec3f(1e30f)));
    const int bigger = scene.addNode(big, "scale_1e30_again", Transform::scale(Vec3f(1e30f)));
    scene.addNode(bigger, "overflowing_box", Transform::translate({0.5f, 0, 0}), scene.addMesh(boxMesh({-1, -1, -1}, {1, 1, 1})));
    scene.updateWorld();
    const std::vector<std::string> warnings = geometryWarnings(scene);
    r.details["warnings"] = warnings;
    if (warnings.empty()) r.fail("geometryWarnings() did not report the overflowing node");
    if (!geometryWarnings(clean).empty()) r.fail("geometryWarnings() warned about a clean scene");
    RenderOptions options;
    options.threads = 2;
    const FrameResult a = Renderer(clean, options).render(0);
    FrameResult b;
    watchdog(120, "rendering a scene with an overflowing transform", [&] { b = Renderer(scene, options).render(0); });
    r.nanPixels = b.stats.nanPixels;
    uint64_t changed = 0;
    for (size_t i = 0; i < a.image.pixels.size(); ++i)
      if (a.image.pixels[i] != b.image.pixels[i]) ++changed;
    r.details["pixels_changed_by_the_overflowing_node"] = changed;
    r.details["pixels"] = a.image.pixels.size();
    if (r.nanPixels > 0) r.fail(fmt::format("{} NaN pixels (zeroed by the renderer)", r.nanPixels));
    if (changed > 0) r.fail(fmt::format("the overflowing node changed {} pixels of the rest of the image", changed));
  } catch (const std::exception& e) {
    ++r.crashes;
    r.fail(std::string("threw: ") + e.what());
  }
  return r;
}

CaseResult caseTemporalStability() {
  CaseResult r;
  r.name = "temporal_stability";
  constexpr float kDolly = 0.02f;
  r.description = "a displaced sphere; the camera dollies 2% closer between frames 0 and 1: the per-pixel change "
                  "between the frames (motion and popping), and the pure LOD popping (frame 1 seen with frame 0's "
                  "tessellation vs its own, same samples), bounded";
  try {
    Scene scene = litSphereScene(1, 32);
    Material& m = scene.materials[0];
    m.displacement.kind = Displacement::Kind::Waves;
    m.displacement.amplitude = 0.08f;
    m.displacement.frequency = 1.5f;
    scene.settings.background = Vec3f(0.f);
    scene.settings.micropolygonPixels = 2;
    scene.film = {96, 96, 4};
    scene.frameCount = 2;
    CameraKey k0{0, scene.camera}, k1{1, scene.camera};
    k1.camera.eye = scene.camera.eye * (1 - kDolly);  // a dolly toward the sphere
    scene.cameraKeys = {k0, k1};
    RenderOptions options;
    options.threads = 2;
    Renderer renderer(scene, options);
    const FrameResult f0 = renderer.render(0);
    const GridBuildSettings lod0 = cameraEdge(scene, renderer.settings());  // scene at frame 0
    GridKdTree engine0;
    engine0.build(scene, lod0);
    const FrameResult f1 = renderer.render(1);
    GridKdTree engine1;
    engine1.build(scene, cameraEdge(scene, renderer.settings()));
    const Image old = renderWith(scene, engine0, renderer.settings(), options.seed, 1, nullptr);
    const Image now = renderWith(scene, engine1, renderer.settings(), options.seed, 1, nullptr);
    auto compare = [](const Image& a, const Image& b, const char* prefix, nlohmann::json& out) {
      double sum = 0, mean = 0, worst = 0;
      uint64_t over1 = 0, over10 = 0;
      for (size_t i = 0; i < a.pixels.size(); ++i) {
        const double va = (a.pixels[i].x + a.pixels[i].y + a.pixels[i].z) / 3, vb = (b.pixels[i].x + b.pixels[i].y + b.pixels[i].z) / 3;
        mean += va;
        sum += std::abs(va - vb);
        worst = std::max(worst, std::abs(va - vb));
      }
      mean /= double(a.pixels.size());
      for (size_t i = 0; i < a.pixels.size(); ++i) {
        const double d = std::abs((a.pixels[i].x + a.pixels[i].y + a.pixels[i].z - b.pixels[i].x - b.pixels[i].y - b.pixels[i].z) / 3);
        if (d > 0.01 * mean) ++over1;
        if (d > 0.10 * mean) ++over10;
      }
      const double relative = mean > 0 ? sum / double(a.pixels.size()) / mean : 0;
      out[std::string(prefix) + "_mean_abs_change_relative_to_mean"] = relative;
      out[std::string(prefix) + "_max_abs_change_relative_to_mean"] = mean > 0 ? worst / mean : 0;
      out[std::string(prefix) + "_pixels_changed_over_1pct_of_mean"] = over1;
      out[std::string(prefix) + "_pixels_changed_over_10pct_of_mean"] = over10;
      return relative;
    };
    compare(f0.image, f1.image, "consecutive_frames", r.details);  // measured: motion and popping
    const double popping = compare(old, now, "lod_popping", r.details);
    r.details["micropolygons_frame0"] = engine0.buildStats().micropolygons;
    r.details["micropolygons_frame1"] = engine1.buildStats().micropolygons;
    r.details["pixels"] = old.pixels.size();
    r.nanPixels = f0.stats.nanPixels + f1.stats.nanPixels;
    // Bounds: measured values with margin (a regression bound, not a perceptual threshold).
    constexpr double kPoppingBound = 0.01;
    r.details["lod_popping_bound"] = kPoppingBound;
    if (popping > kPoppingBound) r.fail(fmt::format("LOD popping {:.4f} of the mean exceeds {}", popping, kPoppingBound));
    if (r.nanPixels > 0) r.fail(fmt::format("{} NaN pixels", r.nanPixels));
    r.notes.push_back("no geomorphing yet: popping is the tessellation rate jumping by powers of two");
  } catch (const std::exception& e) {
    ++r.crashes;
    r.fail(std::string("threw: ") + e.what());
  }
  return r;
}

CaseResult caseCorpus(const std::string& corpusDir, int rays, const std::vector<std::string>& subdirectories) {
  CaseResult r;
  r.name = "corpus_cages";
  r.description = "every OBJ of the corpus (OpenSubdiv regression cages, common test meshes) read as a bilinear mesh: "
                  "closed ones watertight, all build and trace without a crash";
  namespace fs = std::filesystem;
  std::vector<fs::path> files;
  for (const std::string& sub : subdirectories) {
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(fs::path(corpusDir) / sub, ec))
      if (entry.path().extension() == ".obj") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) {
    r.status = Status::Skip;
    r.notes.push_back(fmt::format("no corpus at '{}'", corpusDir));
    return r;
  }
  nlohmann::json perFile = nlohmann::json::object();
  int closed = 0, open = 0, refused = 0, holes = 0;
  for (const fs::path& file : files) {
    nlohmann::json j;
    Stopwatch clock;
    try {
      Mesh mesh = readObj(file.string(), SubdivisionScheme::Bilinear, file.stem().string());
      j["faces"] = mesh.faceVertexCounts.size();
      int maxValence = 0;
      {
        std::vector<int> valence(mesh.positions.size(), 0);
        for (int v : mesh.faceVertexIndices) maxValence = std::max(maxValence, ++valence[v]);
      }
      j["max_vertex_valence"] = maxValence;
      for (const MeshTag& tag : mesh.tags)
        if (tag.name == "hole") { ++holes; j["hole_tags_ignored"] = true; }
      const bool large = mesh.faceVertexCounts.size() > 20000;
      const int n = large ? std::max(rays / 8, 50) : rays;
      const std::optional<std::string> problem = openEdgeProblem(mesh);
      if (!problem) {
        WatertightOptions o;
        o.rays = n;
        o.seed = 7;
        try {
          WatertightResult w = verifyWatertight(mesh, o);
          j["closed"] = true;
          j["inside_method"] = w.insideMethod;
          j["rays"] = w.result.counts.toJson();
          r.counts.add(w.result.counts);
          ++closed;
        } catch (const Error& e) {
          j["closed"] = true;
          j["not_verified"] = e.what();  // e.g. not orientable, no volume
          ++open;
        }
      } else {
        j["closed"] = false;
        j["open_because"] = *problem;
        ++open;
        Scene scene = singleMeshScene(mesh);
        GridKdTree engine;
        engine.build(scene, constantEdge(length(scene.bounds().diagonal()) / 16));
        const RayCounts c = sanityRays(engine, scene.bounds(), n, 9);
        j["rays"] = c.toJson();
        r.counts.add(c);
      }
    } catch (const Error& e) {
      j["refused_by_reader"] = e.what();
      ++refused;
    } catch (const std::exception& e) {
      j["crash"] = e.what();
      ++r.crashes;
    }
    j["seconds"] = clock.seconds();
    perFile[file.parent_path().filename().string() + "/" + file.filename().string()] = j;
  }
  r.details["files"] = files.size();
  r.details["closed_and_verified"] = closed;
  r.details["open_or_unverifiable"] = open;
  r.details["refused_by_reader"] = refused;
  r.details["per_file"] = perFile;
  if (holes > 0)
    r.notes.push_back(fmt::format("{} `t hole` tags are ignored: the planar engine renders hole faces", holes));
  r.notes.push_back("catmark_* cages are read and traced as bilinear cages: their Catmull-Clark limit surfaces are "
                    "not verified here (that needs inside points and patch orientation from the limit surface)");
  if (r.crashes > 0) r.fail(fmt::format("{} files threw something other than razor::Error", r.crashes));
  if (!r.counts.clean()) r.fail("a closed cage leaked or a trace went wrong");
  return r;
}

// ---------------------------------------------------------------------------------------------
// The suite

std::vector<std::string> caseNames() {
  return {"shared_vertices_and_edges", "grazing_box", "scale_1e-4", "scale_1e6", "offset_1.5e5",
          "tiny_micropolygons", "degenerate_patches", "duplicated_geometry", "nan_inf_rays", "nan_inf_geometry",
          "shadow_acne_scale_1e-4", "shadow_acne_scale_1", "shadow_acne_scale_1e4", "light_leak_scale_1e-4",
          "light_leak_scale_1", "light_leak_scale_1e4", "temporal_stability",
          "corpus_cages"};
}

std::vector<CaseResult> runAll(const SuiteOptions& o, const std::function<void(const std::string&)>& progress) {
  std::vector<std::pair<std::string, std::function<CaseResult()>>> cases = {
      {"shared_vertices_and_edges", [&] { return caseSharedVerticesAndEdges(o.rays); }},
      {"grazing_box", [&] { return caseGrazingBox(o.rays); }},
      {"scale_1e-4", [&] { return caseScale("scale_1e-4", 1e-4f, Vec3f(0.f), o.rays); }},
      {"scale_1e6", [&] { return caseScale("scale_1e6", 1e6f, Vec3f(0.f), o.rays); }},
      {"offset_1.5e5", [&] { return caseScale("offset_1.5e5", 1, Vec3f(1.5e5f), o.rays); }},
      {"tiny_micropolygons", [&] { return caseTinyMicropolygons(o.rays); }},
      {"degenerate_patches", [&] { return caseDegeneratePatches(o.rays); }},
      {"duplicated_geometry", [&] { return caseDuplicatedGeometry(o.rays); }},
      {"nan_inf_rays", [&] { return caseNanInfRays(o.rays); }},
      {"nan_inf_geometry", [&] { return caseNanInfGeometry(); }},
      {"shadow_acne_scale_1e-4", [&] { return caseShadowAcne(1e-4f); }},
      {"shadow_acne_scale_1", [&] { return caseShadowAcne(1); }},
      {"shadow_acne_scale_1e4", [&] { return caseShadowAcne(1e4f); }},
      {"light_leak_scale_1e-4", [&] { return caseLightLeak(1e-4f); }},
      {"light_leak_scale_1", [&] { return caseLightLeak(1); }},
      {"light_leak_scale_1e4", [&] { return caseLightLeak(1e4f); }},
      {"temporal_stability", [&] { return caseTemporalStability(); }},
      {"corpus_cages", [&] {
         if (o.corpusDir.empty()) {
           CaseResult r;
           r.name = "corpus_cages";
           r.status = Status::Skip;
           r.notes.push_back("no --corpus given");
           return r;
         }
         return caseCorpus(o.corpusDir, std::max(o.rays / 4, 100));
       }},
  };
  for (const std::string& name : o.only)
    if (std::none_of(cases.begin(), cases.end(), [&](const auto& c) { return c.first == name; }))
      throw Error("no hard case named '{}' (the cases: {})", name, fmt::join(caseNames(), ", "));
  std::vector<CaseResult> results;
  for (auto& [name, run] : cases) {
    if (!o.only.empty() && std::find(o.only.begin(), o.only.end(), name) == o.only.end()) continue;
    if (progress) progress(name);
    Stopwatch clock;
    CaseResult r;
    try {
      r = run();
    } catch (const std::exception& e) {
      r.name = name;
      ++r.crashes;
      r.fail(std::string("threw: ") + e.what());
    }
    r.details["seconds"] = clock.seconds();
    results.push_back(std::move(r));
  }
  return results;
}

nlohmann::json suiteJson(const std::vector<CaseResult>& results) {
  nlohmann::json cases = nlohmann::json::array();
  RayCounts total;
  uint64_t nan = 0, crashes = 0, failed = 0, skipped = 0;
  for (const CaseResult& r : results) {
    cases.push_back(r.toJson());
    total.add(r.counts);
    nan += r.nanPixels;
    crashes += r.crashes;
    failed += r.status == Status::Fail;
    skipped += r.status == Status::Skip;
  }
  nlohmann::json totals = total.toJson();
  totals["nan_pixels"] = nan;
  totals["crashes"] = crashes;
  totals["cases"] = results.size();
  totals["cases_failed"] = failed;
  totals["cases_skipped"] = skipped;
  return {{"cases", cases}, {"totals", totals}};
}

std::string suiteTable(const std::vector<CaseResult>& results) {
  std::string out = fmt::format("{:<28} {:>6} {:>9} {:>7} {:>7} {:>7} {:>7} {:>7} {:>6} {:>6}\n", "case", "status", "rays",
                                "misses", "doubles", "winding", "occl", "wrong", "nanpx", "crash");
  for (const CaseResult& r : results) {
    const RayCounts& c = r.counts;
    out += fmt::format("{:<28} {:>6} {:>9} {:>7} {:>7} {:>7} {:>7} {:>7} {:>6} {:>6}\n", r.name, statusName(r.status), c.rays,
                       c.misses, c.doubleHits, c.windingErrors, c.occludedMisses, c.wrongClosest, r.nanPixels, r.crashes);
    for (const std::string& note : r.notes) out += "    " + note + "\n";
  }
  return out;
}

}  // namespace razor::verify
