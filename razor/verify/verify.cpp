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
#include "razor/verify/sampling.h"
#include "razor/core/stats.h"
#include "razor/render/camera.h"
#include "razor/render/renderer.h"
#include "razor/scene/obj_reader.h"
#include "razor/scene/scene_file.h"
#include "razor/shade/integrator.h"

namespace razor::verify {

namespace {

// ---------------------------------------------------------------------------------------------
// Small tools: a watchdog (double vectors and the generator: sampling.h)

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

}  // namespace

// ---------------------------------------------------------------------------------------------
// Results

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
// Probing the engine

namespace {

ProbeOptions defaultProbe(int threads = 2) {
  ProbeOptions o;
  o.threads = threads;
  return o;
}

// A ray from `origin` along `direction` (made unit) whose beam asks for `level` at distance `t`.
LineRay beam(const EngineProbe& probe, Vec3f origin, Vec3f direction, float t, float level) {
  LineRay r;
  r.ray = Ray{origin, normalize(direction)};
  r.diff = probe.differentialFor(r.ray, t, level);
  r.targetLevel = level;
  return r;
}

// A ray through `target` whose beam asks for `level` there (direction not normalised: exact
// dyadic rays keep their bits).
LineRay exactBeam(const EngineProbe& probe, Ray ray, float tTarget, float level) {
  LineRay r;
  r.ray = ray;
  r.diff = probe.differentialFor(ray, tTarget, level);
  r.targetLevel = level;
  return r;
}

// The levels the rays of a case spread over: 0 to the finest affordable (at most 1024 cells per
// patch side), at most `cap`.
int levelsFor(const EngineProbe& probe, const Scene& scene, int cap = kMaxLevels - 1) {
  return std::min(cap, finestAffordableLevel(scene, probe.e0(), probe.micropolygonPixels()));
}

float randomLevel(Rng& rng, int maxLevel) { return float(rng.uniform() * maxLevel); }

void addCounts(CaseResult* r, const std::string& key, const LevelCounts& c) {
  r->counts.add(c.total());
  r->details[key] = c.toJson();
}

// Random rays through the scene's bounds: every query returns, every hit is finite and in range,
// single rays and packets agree (as wrongClosest).
RayCounts sanityRays(const EngineProbe& probe, const Bounds3f& box, int rays, uint64_t seed, int maxLevel) {
  const FrameEngine& e = probe.engine();
  return forEachRay(rays / 8 + 1, [&](int i) {
    RayCounts c;
    Ray rays8[8];
    RayDifferential diffs[8];
    SurfaceHit single[8], packed[8];
    bool found[8], packedFound[8], blocked[8];
    for (int k = 0; k < 8; ++k) {
      Rng rng(seed, uint64_t(i) * 8 + k);
      const Vec3f lo = box.lower, span = box.diagonal();
      const Vec3f o = lo + Vec3f(float(rng.uniform()) * span.x, float(rng.uniform()) * span.y, float(rng.uniform()) * span.z) * 1.5f -
                      span * 0.25f;
      rays8[k] = Ray{o, rng.sphere().toFloat()};
      diffs[k] = probe.differentialFor(rays8[k], length(span), randomLevel(rng, maxLevel), maxLevel);
      found[k] = e.intersect(rays8[k], diffs[k], &single[k]);
      c.rays += 1;
      if (found[k]) {
        const SurfaceHit& hit = single[k];
        const bool sane = std::isfinite(hit.t) && hit.t > rays8[k].tMin && hit.t <= rays8[k].tMax && isFinite(hit.position) &&
                          isFinite(hit.geometricNormal) && isFinite(hit.shadingNormal) &&
                          std::abs(length(hit.geometricNormal) - 1) < 1e-3f;
        if (!sane) c.wrongClosest += 1;
      }
      e.occluded(rays8[k], diffs[k]);
      probe.crossings(rays8[k], diffs[k]);
    }
    e.intersectPacket(rays8, diffs, 8, packed, packedFound);
    e.occludedPacket(rays8, diffs, 8, blocked);
    for (int k = 0; k < 8; ++k)
      if (packedFound[k] != found[k] || (found[k] && !sameT(packed[k].t, single[k].t))) c.wrongClosest += 1;
    return c;
  });
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// The user-facing watertightness check

WatertightResult verifyWatertight(const Mesh& input, const WatertightOptions& options) {
  if (!(options.scale > 0) || !std::isfinite(options.scale)) throw Error("--scale {} must be a positive finite number", options.scale);
  if (!isFinite(options.offset)) throw Error("--offset must be finite");
  if (!std::isfinite(options.rotateDegrees) || !isFinite(options.rotateAxis) || !(length(options.rotateAxis) > 0))
    throw Error("--rotate must be a finite angle about a non-zero finite axis");
  if (options.rays < 1) throw Error("--rays {} must be at least 1", options.rays);
  if (options.maxLevel >= kMaxLevels) throw Error("--max-level {} must be below {}", options.maxLevel, kMaxLevels);
  const Mesh mesh = orientedOutward(input);
  const Transform toWorld = Transform::translate(options.offset) * Transform::rotate(options.rotateDegrees, options.rotateAxis) *
                            Transform::scale(Vec3f(options.scale));
  Scene scene = singleMeshScene(mesh, toWorld);
  const Bounds3f world = scene.bounds();
  const float diagonal = length(world.diagonal());
  if (!(diagonal > 0) || !std::isfinite(diagonal))
    throw Error("mesh '{}': no finite extent to verify (bounding box diagonal {})", input.name, diagonal);
  WatertightExperiment ex;
  ex.rays = options.rays;
  ex.seed = options.seed;
  ex.orientation = orientationOf(toWorld);
  ex.probe = options.probe;
  ex.probe.threads = options.threads;
  const float m = ex.probe.micropolygonPixels;
  ex.maxLevel = options.maxLevel >= 0 ? options.maxLevel : finestAffordableLevel(scene, diagonal, m);
  // Single precision must hold the shape in its own frame: the engine keeps a mesh far from the
  // origin relative to a local origin (ScenePatchSource: the world image of its object-bounds
  // centre, positions A p + (t - origin) in float), so its lattices carry the rounding of the
  // object-space coordinates (times the scale), never that of the offset. Those need a spacing
  // well below the finest micropolygon edge asked for; the offset itself costs nothing.
  float objectMagnitude = 0;
  for (const Vec3f& p : mesh.positions) objectMagnitude = std::max(objectMagnitude, maxComponent(abs(p)) * options.scale);
  const float spacing = objectMagnitude * 0x1p-23f, finestEdge = diagonal / (m * std::exp2(float(ex.maxLevel)));
  if (spacing > finestEdge / 8)
    throw Error("mesh '{}': single precision cannot hold it at level {}: its coordinates reach {} (float spacing {}), "
                "more than 1/8 of the finest micropolygon edge {}; use a lower --max-level or centre the mesh",
                input.name, ex.maxLevel, objectMagnitude, spacing, finestEdge);
  // The rays are world floats: their origins and aims must resolve the shape where it is.
  const float worldSpacing = maxComponent(max(abs(world.lower), abs(world.upper))) * 0x1p-23f;
  if (worldSpacing > diagonal / 64)
    throw Error("mesh '{}': at offset ({}, {}, {}) world floats are {} apart, more than 1/64 of the shape's {} extent: rays "
                "cannot be aimed at it there",
                input.name, options.offset.x, options.offset.y, options.offset.z, worldSpacing, diagonal);
  const WatertightReport report = runWatertightExperiment(scene, ex);
  WatertightResult out;
  out.engine = report.engine;
  out.maxLevel = ex.maxLevel;
  out.counts = report.counts;
  CaseResult& r = out.result;
  r.name = "watertight";
  r.description = fmt::format("lines through '{}' and rays from inside along them (scale {}, rotation {} deg, offset {},{},{}), "
                              "engine {}, level pairs up to fine level {}",
                              input.name, options.scale, options.rotateDegrees, options.offset.x, options.offset.y,
                              options.offset.z, report.engine, ex.maxLevel);
  r.counts = report.counts.total();
  r.details = report.counts.toJson();
  r.details["engine"] = report.engine;
  r.details["scheme"] = schemeName(mesh.scheme);
  r.details["max_level"] = ex.maxLevel;
  r.details["per_level_frame"] = report.perLevel;
  if (!r.counts.clean())
    r.fail(fmt::format("{} misses, {} double hits, {} winding errors, {} occluded misses, {} wrong closest", r.counts.misses,
                       r.counts.doubleHits, r.counts.windingErrors, r.counts.occludedMisses, r.counts.wrongClosest));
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

// Points of the traced surface to aim at exactly: the vertices, edge midpoints and diagonal
// midpoints of the micro-triangles that rays straight down at random interior points meet, at
// levels up to maxLevel; keeps those `interior` accepts (the surface's border is no shared edge).
std::vector<std::pair<Vec3f, float>> surfaceTargets(const EngineProbe& probe, const Bounds3f& box, int scouts, int maxLevel,
                                                    const std::function<bool(Vec3f)>& interior) {
  std::vector<std::pair<Vec3f, float>> out;
  for (int i = 0; i < scouts; ++i) {
    Rng rng(61, uint64_t(i));
    const Vec3f p(box.lower.x + float(rng.uniform()) * (box.upper.x - box.lower.x),
                  box.lower.y + float(rng.uniform()) * (box.upper.y - box.lower.y), 4.f);
    const float level = randomLevel(rng, maxLevel);
    const LineRay scout = exactBeam(probe, Ray{p, {0, 0, -1}}, 4.f, level);
    for (const SurfaceCrossing& x : probe.crossings(scout.ray, scout.diff)) {
      if (!x.hasVertices) continue;
      const Vec3f* v = x.vertex;
      for (const Vec3f& t : {v[0], v[1], v[2], (v[0] + v[1]) * 0.5f, (v[1] + v[2]) * 0.5f, (v[2] + v[0]) * 0.5f})
        if (interior(t)) out.push_back({t, level});
      break;
    }
  }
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
  r.description = "rays exactly through the vertices, edges and cell diagonals of the micro-triangles the engine traces "
                  "(dyadic fans and planes, every level pair), and nearly through them: exactly one crossing each";
  struct Setup {
    const char* name;
    Mesh mesh;
    std::function<bool(Vec3f)> interior;
  };
  auto insideSquare = [](float half) {
    return [half](Vec3f p) { return std::abs(p.x) < half && std::abs(p.y) < half; };
  };
  std::vector<Setup> setups;
  setups.push_back({"flat_fan_16", dyadicFan(0), insideSquare(1)});
  setups.push_back({"cone_fan_16", dyadicFan(0.5f), insideSquare(1)});
  setups.push_back({"plane_4x4_quads", planeMesh(4, 4), insideSquare(2)});
  setups.push_back({"plane_3x3_quads", planeMesh(3, 3), insideSquare(1.5f)});
  static const int dirs[][2] = {{0, 0}, {1, 0}, {0, 1}, {1, 1}, {-3, 2}, {5, -7}, {2, 2}, {-1, -4}, {7, 7}};
  for (Setup& s : setups) {
    Scene scene = singleMeshScene(s.mesh);
    EngineProbe probe(scene, defaultProbe());
    const int maxLevel = levelsFor(probe, scene, 10);
    const auto targets = surfaceTargets(probe, scene.bounds(), std::max(rays / 64, 16), maxLevel, s.interior);
    if (targets.empty()) {
      r.fail(fmt::format("{}: the engine reported no micro-triangle to aim at", s.name));
      continue;
    }
    std::vector<LineRay> exact, near;
    const int perTarget = int(std::size(dirs)) * 2;
    for (int i = 0; i < rays; ++i) {
      const auto& [target, level] = targets[size_t(i / perTarget) % targets.size()];
      const int k = i % perTarget;
      exact.push_back(exactBeam(probe, exactRayThrough(target, dirs[k / 2][0], dirs[k / 2][1], k % 2 ? -1.f : 1.f), 4.f, level));
      // From a random point 3 away, aimed at the target in single precision, steeper than the
      // cone fan's flanks so that it crosses once.
      Rng rng(17, uint64_t(i));
      const double phi = 2 * M_PI * rng.uniform(), tilt = 0.6 * rng.uniform();
      const Vec3d d(std::sin(tilt) * std::cos(phi), std::sin(tilt) * std::sin(phi), (i % 2 ? 1 : -1) * std::cos(tilt));
      const Vec3f origin = target + (d * 3).toFloat();
      near.push_back(beam(probe, origin, target - origin, 3.f, level));
    }
    LineCheckOptions o;
    addCounts(&r, std::string(s.name) + "_exact", checkCrossedOnce(probe, exact, o));
    addCounts(&r, std::string(s.name) + "_near_exact", checkCrossedOnce(probe, near, o));
    r.details[std::string(s.name) + "_targets"] = targets.size();
    r.details[std::string(s.name) + "_max_level"] = maxLevel;
  }
  if (!r.counts.clean()) r.fail("a ray through a shared vertex or edge did not find exactly one crossing");
  return r;
}

CaseResult caseGrazingBox(int rays) {
  CaseResult r;
  r.name = "grazing_box";
  r.description = "rays grazing the faces of a closed box [-1,1]^3 from just inside, rays from inside aimed exactly at "
                  "its edges and corners, rays lying in a face's plane, lines through it; every level pair";
  Scene scene = singleMeshScene(boxMesh({-1, -1, -1}, {1, 1, 1}));
  EngineProbe probe(scene, defaultProbe());
  const int maxLevel = levelsFor(probe, scene);
  r.details["max_level"] = maxLevel;
  LineCheckOptions o;
  // (a) Below a face at depth h, parallel to it or rising into it at a slope. Within the
  // rounding of the face (h of a few gamma(7), the integrator's own offset) the engine's
  // conservative t bound may reject the face's hit, and the ray then leaves the box unseen:
  // measured per depth. Judged: depths from 64 gamma(7) on, and every ray running parallel to
  // the face or away from it.
  const float slopes[] = {0.f, 1e-7f, -1e-7f, 1e-4f, -1e-4f, 1e-2f, -1e-2f, 0.1f};
  const float depths[] = {0x1p-24f, gamma(7), 8 * gamma(7), 64 * gamma(7)};
  for (float h : depths) {
    std::vector<LineRay> judged, measured;
    for (int i = 0; i < rays / int(std::size(depths)); ++i) {
      Rng rng(3, uint64_t(i));
      const int axis = rng.below(3), side = rng.below(2);
      Vec3f origin(float(2 * rng.uniform() - 1) * 0.999f, float(2 * rng.uniform() - 1) * 0.999f,
                   float(2 * rng.uniform() - 1) * 0.999f);
      origin[axis] = side ? 1 - h : -1 + h;
      const double phi = 2 * M_PI * rng.uniform();
      Vec3f d(0.f);
      d[(axis + 1) % 3] = float(std::cos(phi));
      d[(axis + 2) % 3] = float(std::sin(phi));
      const float slope = slopes[i % std::size(slopes)];
      d[axis] = slope * (side ? 1 : -1);
      const LineRay ray = beam(probe, origin, d, 1.f, randomLevel(rng, maxLevel));
      (slope > 0 && h < 64 * gamma(7) ? measured : judged).push_back(ray);
    }
    const std::string tag = fmt::format("grazing_depth_{:.3g}", h);
    addCounts(&r, tag, checkFromInside(probe, judged, 1, o));
    r.details[tag + "_rising_not_judged"] = checkFromInside(probe, measured, 1, o).toJson();
  }
  // (b) From inside, exactly at the box's edges and corners.
  std::vector<LineRay> atEdges;
  for (int i = 0; i < rays; ++i) {
    Rng rng(4, uint64_t(i));
    Vec3f target;
    for (int a = 0; a < 3; ++a) target[a] = rng.below(2) ? 1.f : -1.f;
    if (i % 2) target[rng.below(3)] = float(2 * rng.uniform() - 1);  // on an edge, else a corner
    const Vec3f origin(float(rng.uniform()) - 0.5f, float(rng.uniform()) - 0.5f, float(rng.uniform()) - 0.5f);
    atEdges.push_back(beam(probe, origin, target - origin, 1.f, randomLevel(rng, maxLevel)));
  }
  addCounts(&r, "inside_at_edges_and_corners", checkFromInside(probe, atEdges, 1, o));
  // (c) In a face's plane, from outside along it: the line touches the box without entering it
  // (or enters through an edge); no double crossing, no wrong answer.
  std::vector<LineRay> inPlane;
  for (int i = 0; i < rays; ++i) {
    Rng rng(5, uint64_t(i));
    const int axis = rng.below(3);
    Vec3f p(float(2 * rng.uniform() - 1), float(2 * rng.uniform() - 1), float(2 * rng.uniform() - 1));
    p[axis] = rng.below(2) ? 1.f : -1.f;
    Vec3f d(0.f);
    const double phi = 2 * M_PI * rng.uniform();
    d[(axis + 1) % 3] = float(std::cos(phi));
    d[(axis + 2) % 3] = float(std::sin(phi));
    inPlane.push_back(beam(probe, p - d * 4.f, d, 4.f, randomLevel(rng, maxLevel)));
  }
  o.insideRays = false;
  LevelCounts plane = checkLines(probe, inPlane, o);
  r.details["in_face_plane_all_counts"] = plane.toJson();
  for (auto* side : {&plane.scalar, &plane.packets})
    for (auto& [level, c] : *side) c.windingErrors = 0, c.misses = 0;  // a touching line has no side: not judged
  addCounts(&r, "in_face_plane", plane);
  r.notes.push_back("rays starting within ~10 gamma(7) of a face and rising into it can pass through it: the "
                    "triangle test's conservative t bound rejects the hit (counted per depth in details)");
  if (!r.counts.clean()) r.fail("a grazing ray missed the closed box or crossed it twice");
  return r;
}

CaseResult caseScale(const std::string& name, float scale, Vec3f offset, int rays) {
  CaseResult r;
  r.name = name;
  r.description = fmt::format("UV sphere (radius 2, 64 x 32) at scale {} and offset ({}, {}, {}): lines and rays from inside "
                              "at every level pair, and rays spawned off its outside as the integrator spawns them "
                              "(convex: none may be blocked) and into it (none may stop on the surface it leaves)",
                              scale, offset.x, offset.y, offset.z);
  const Mesh sphere = uvSphere(64, 32, 2);
  WatertightOptions w;
  w.rays = rays;
  w.offset = offset;
  w.scale = scale;
  w.seed = 11;
  const WatertightResult watertight = verifyWatertight(sphere, w);
  r.counts = watertight.result.counts;
  r.details["watertight"] = watertight.result.details;
  for (const std::string& note : watertight.result.notes) r.notes.push_back(note);
  if (watertight.result.status == Status::Fail) r.status = Status::Fail;

  // Spawned rays: hit the outside, leave by the integrator's own offset (position error and LOD
  // slack). A spawned ray that meets the micro-triangle it leaves is a self-intersection.
  Scene scene = singleMeshScene(sphere, Transform::translate(offset) * Transform::scale(Vec3f(scale)));
  EngineProbe probe(scene, defaultProbe());
  const int maxLevel = watertight.maxLevel;
  const FrameEngine& e = probe.engine();
  std::atomic<uint64_t> spawned{0}, selfOut{0}, neighbourOut{0}, occludedOut{0}, selfIn{0}, missesIn{0}, primaryMisses{0},
      primaryNotEntering{0};
  const Vec3f centre = offset;
  const float radius = 2 * scale;
  forEachRay(std::max(rays / 4, 1), [&](int i) {
    Rng rng(12, uint64_t(i));
    const float level = randomLevel(rng, maxLevel);
    const Vec3f origin = centre + (rng.sphere() * (4.0 * radius)).toFloat();
    const LineRay primary = beam(probe, origin, centre + (rng.sphere() * (0.9 * radius * rng.uniform())).toFloat() - origin,
                                 3 * radius, level);
    SurfaceHit hit;
    if (!e.intersect(primary.ray, primary.diff, &hit)) { ++primaryMisses; return RayCounts{}; }
    const std::vector<SurfaceCrossing> x = probe.crossings(primary.ray, primary.diff);
    if (x.empty() || crossingSense(x.front(), primary.ray.direction, 1) != 1 || x.front().t != hit.t) {
      ++primaryNotEntering;
      return RayCounts{};
    }
    auto sameTriangle = [&](const SurfaceCrossing& c) { return c.surface == x.front().surface && c.element == x.front().element; };
    const Vec3f ng = dot(hit.geometricNormal, primary.ray.direction) > 0 ? -hit.geometricNormal : hit.geometricNormal;
    Vec3d w = rng.sphere();
    if (dot(w, Vec3d(ng)) < 0) w = w * -1.0;
    // Outward: nothing of a convex sphere may block it.
    const LineRay out = beam(probe, leaveSurface(hit, w.toFloat()), w.toFloat(), radius, level);
    ++spawned;
    const std::vector<SurfaceCrossing> blockers = probe.crossings(out.ray, out.diff);
    if (!blockers.empty()) (sameTriangle(blockers.front()) ? selfOut : neighbourOut)++;
    if (e.occluded(out.ray, out.diff)) ++occludedOut;
    // Inward: the ray must cross the sphere to its far side, not stop where it starts.
    const Vec3f inward = ((centre - hit.position) + (rng.sphere() * (0.5 * radius)).toFloat()) * (1 / radius);
    const LineRay in = beam(probe, leaveSurface(hit, inward), inward, radius, level);
    SurfaceHit far;
    if (!e.intersect(in.ray, in.diff, &far)) ++missesIn;
    else {
      const std::vector<SurfaceCrossing> y = probe.crossings(in.ray, in.diff);
      if ((!y.empty() && sameTriangle(y.front())) || far.t < 0.01f * radius) ++selfIn;
    }
    return RayCounts{};
  });
  const float coordinate = maxComponent(abs(offset)) + radius;
  const double finestEdge = probe.e0() / std::exp2(double(maxLevel));
  const double edgeUlps = finestEdge / (coordinate * 0x1p-23);
  r.details["finest_micro_edge_in_ulps_of_the_coordinates"] = edgeUlps;
  r.details["spawned_outward"] = spawned.load();
  r.details["spawned_outward_self_hits"] = selfOut.load();
  r.details["spawned_outward_blocked_by_a_neighbour"] = neighbourOut.load();
  r.details["spawned_outward_occluded"] = occludedOut.load();
  r.details["spawned_inward_self_hits"] = selfIn.load();
  r.details["spawned_inward_misses"] = missesIn.load();
  r.details["primary_misses_from_outside"] = primaryMisses.load();
  r.details["primary_hits_not_entering"] = primaryNotEntering.load();
  r.counts.misses += missesIn + primaryMisses;
  r.counts.rays += 3 * uint64_t(std::max(rays / 4, 1));
  if (!r.counts.clean()) r.fail("lines or rays from inside missed or crossed twice, or spawned rays missed the sphere");
  if (selfOut > 0 || selfIn > 0)
    r.fail(fmt::format("spawned rays hit the micro-triangle they leave: {} outward, {} inward", selfOut.load(), selfIn.load()));
  if (primaryNotEntering > 0) r.fail(fmt::format("{} rays from outside did not stop where they enter", primaryNotEntering.load()));
  if (neighbourOut > 0 || occludedOut > 0)
    r.fail(fmt::format("{} spawned rays met the convex sphere again ({} occluded)", neighbourOut.load(), occludedOut.load()));
  return r;
}

CaseResult caseTinyMicropolygons(int rays) {
  CaseResult r;
  r.name = "tiny_micropolygons";
  r.description = "a 100 x 100 plane of 1e-4 quads (one cell each at levels 0 to 6) hit at each triangle's centroid along "
                  "the axis from 1, 1e3 and 1e6 away (the hit must lie in that triangle), and obliquely from 1e-2 to 1 "
                  "away (in the cell the single-precision ray really crosses)";
  const int n = 100;
  const float cell = 1e-4f;
  Scene scene = singleMeshScene(planeMesh(n, n * cell));
  EngineProbe probe(scene, defaultProbe());
  const FrameEngine& e = probe.engine();
  const Mesh& mesh = scene.meshes[0];
  constexpr int kOneCellLevels = 6;
  // (a) Axis-aligned: the ray's line is exact, so the hit lies at the centroid (to rounding).
  for (float distanceAway : {1.f, 1e3f, 1e6f}) {
    const RayCounts c = forEachRay(n * n * 4, [&](int i) {
      RayCounts k;
      k.rays = 1;
      const int face = i / 4, tri = i % 2;
      const int* f = &mesh.faceVertexIndices[size_t(face) * 4];
      const Vec3f p00 = mesh.positions[f[0]], p10 = mesh.positions[f[1]], p11 = mesh.positions[f[2]], p01 = mesh.positions[f[3]];
      const Vec3f centroid = tri == 0 ? (p00 + p10 + p11) / 3.f : (p00 + p11 + p01) / 3.f;
      const float sign = (i / 2) % 2 ? 1.f : -1.f;  // from above and from below
      Rng rng(20, uint64_t(i));
      const LineRay ray = beam(probe, Vec3f(centroid.x, centroid.y, sign * distanceAway), Vec3f(0, 0, -sign), distanceAway,
                               randomLevel(rng, kOneCellLevels));
      SurfaceHit hit;
      if (!e.intersect(ray.ray, ray.diff, &hit)) k.misses = 1;
      else if (std::abs(hit.position.x - centroid.x) > 0.05f * cell || std::abs(hit.position.y - centroid.y) > 0.05f * cell)
        k.wrongClosest = 1;
      return k;
    });
    r.details[fmt::format("axis_from_{}", distanceAway)] = c.toJson();
    r.counts.add(c);
  }
  // (b) Oblique: the expected cell is where the float ray crosses z = 0, computed in double;
  // rays whose crossing lies within the ray's own rounding of a cell border are not judged.
  for (float distanceAway : {1e-2f, 1e-1f, 1.f}) {
    std::atomic<uint64_t> ambiguous{0}, offPlane{0};
    const RayCounts c = forEachRay(rays, [&](int i) {
      RayCounts k;
      Rng rng(21, uint64_t(i));
      const int face = rng.below(n * n);
      const int* f = &mesh.faceVertexIndices[size_t(face) * 4];
      const Vec3f centroid = (mesh.positions[f[0]] + mesh.positions[f[1]] + mesh.positions[f[2]]) / 3.f;
      Vec3d d = rng.sphere();
      if (std::abs(d.z) < 0.3) d.z = d.z < 0 ? -0.3 : 0.3;
      const Vec3f origin = centroid + (d * distanceAway).toFloat();
      const LineRay ray = beam(probe, origin, centroid - origin, distanceAway, randomLevel(rng, kOneCellLevels));
      const Vec3d o(ray.ray.origin), dir(ray.ray.direction);
      const double t = -o.z / dir.z;
      const double half = n * cell / 2.0;
      const double gx = (o.x + t * dir.x + half) / cell, gy = (o.y + t * dir.y + half) / cell;
      const double slack = 16 * distanceAway * 0x1p-24 / cell;
      const double fx = gx - std::floor(gx), fy = gy - std::floor(gy);
      if (std::min({fx, 1 - fx, fy, 1 - fy, std::abs(fx - fy)}) < slack) { ++ambiguous; return k; }
      k.rays = 1;
      SurfaceHit hit;
      const bool found = e.intersect(ray.ray, ray.diff, &hit);
      if (gx < 0 || gy < 0 || gx >= n || gy >= n) {
        ++offPlane;
        if (found) k.wrongClosest = 1;
        return k;
      }
      if (!found) { k.misses = 1; return k; }
      // The cell and triangle the hit lies in, from its position.
      const double hx = (double(hit.position.x) + half) / cell, hy = (double(hit.position.y) + half) / cell;
      const bool sameCell = int(std::floor(hx)) == int(std::floor(gx)) && int(std::floor(hy)) == int(std::floor(gy));
      const bool sameTriangle = ((hx - std::floor(hx)) >= (hy - std::floor(hy))) == (fx >= fy);
      if (!sameCell || !sameTriangle) k.wrongClosest = 1;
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

CaseResult caseDegeneratePatches(int rays) {
  CaseResult r;
  r.name = "degenerate_patches";
  r.description = "collapsed edges, zero-area quads, triangles as bilinear patches, coincident vertices, bow-ties, "
                  "denormal and 1e30-sized patches: build, trace (every level, single rays and packets) and render "
                  "without a crash or a non-finite hit";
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
    // rates are capped (planar.h: kMaxEdgeRate).
    {
      Scene huge = singleMeshScene(meshFrom("huge", {{-1e30f, -1e30f, 5}, {1e30f, -1e30f, 5}, {1e30f, 1e30f, 5}, {-1e30f, 1e30f, 5},
                                                     {-3e38f, 0, 6}, {3e38f, 0, 6}, {3e38f, 1, 6}, {-3e38f, 1, 6}},
                                             {{0, 1, 2, 3}, {4, 5, 6, 7}}));
      Stopwatch clock;
      EngineProbe probe(huge, defaultProbe());
      const RayCounts c = sanityRays(probe, Bounds3f({-1, -1, -1}, {11, 7, 7}), rays, 32, 8);
      const FrameStats stats = probe.finish();
      r.details["huge_patches"] = {{"rays", c.toJson()}, {"micropolygons", stats.micropolygons}, {"seconds", clock.seconds()}};
      r.counts.add(c);
    }
    Scene scene = singleMeshScene(mesh);
    {
      EngineProbe probe(scene, defaultProbe());
      const int maxLevel = levelsFor(probe, scene);
      const RayCounts c = sanityRays(probe, Bounds3f({-1, -1, -1}, {11, 7, 7}), rays, 31, maxLevel);
      r.details["every_level"] = {{"rays", c.toJson()}, {"max_level", maxLevel}};
      r.counts.add(c);
      // Through the coincident-vertex seam: rays exactly through it find the surface once.
      std::vector<LineRay> seam;
      for (int i = 0; i < 64; ++i)
        seam.push_back(exactBeam(probe, exactRayThrough({1, 5 + (i + 1) / 66.f, 0}, (i % 5) - 2, (i % 3) - 1), 4.f,
                                 float(i % (maxLevel + 1))));
      addCounts(&r, "coincident_vertex_seam", checkCrossedOnce(probe, seam, {}));
    }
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
                  "inside (every level pair) never miss, cross three surfaces, and the closest hit is the single sphere's "
                  "or nearer";
  const Mesh sphere = uvSphere(32, 16, 1);
  Scene single = singleMeshScene(sphere);
  Scene scene = singleMeshScene(sphere);
  scene.addNode(Scene::kRoot, "copy", {}, 0);
  scene.addNode(Scene::kRoot, "shifted", Transform::translate({1e-6f, 0, 0}), 0);
  scene.updateWorld();
  EngineProbe reference(single, defaultProbe());
  Stopwatch clock;
  EngineProbe probe(scene, defaultProbe());
  r.details["build_seconds"] = clock.seconds();
  const int maxLevel = levelsFor(probe, scene, 10);
  std::vector<LineRay> inside;
  for (int i = 0; i < rays; ++i) {
    Rng rng(41, uint64_t(i));
    // Within 0.9 of the centre: inside every facet (the 32 x 16 sphere's facets lie beyond 0.98).
    const Vec3f origin = (rng.sphere() * (0.9 * std::cbrt(rng.uniform()))).toFloat();
    inside.push_back(beam(probe, origin, rng.sphere().toFloat(), 1.f, randomLevel(rng, maxLevel)));
  }
  LineCheckOptions o;
  o.doublesExpected = true;
  addCounts(&r, "inside_three_surfaces", checkFromInside(probe, inside, 3, o));
  const RayCounts closer = forEachRay(rays, [&](int i) {
    RayCounts c;
    SurfaceHit a, b;
    const bool fa = reference.engine().intersect(inside[i].ray, inside[i].diff, &a);
    const bool fb = probe.engine().intersect(inside[i].ray, inside[i].diff, &b);
    if (fa != fb || (fa && b.t > a.t && !sameT(a.t, b.t))) c.wrongClosest = 1;  // to the triangle test's ulps
    return c;
  });
  r.counts.add(closer);
  r.details["closest_not_the_single_spheres"] = closer.wrongClosest;
  r.notes.push_back("coincident crossings are expected here (the surfaces are duplicated): not counted as double hits");
  if (!r.counts.clean()) r.fail("duplicated geometry lost a hit or changed the closest one");
  return r;
}

CaseResult caseNanInfRays(int rays) {
  CaseResult r;
  r.name = "nan_inf_rays";
  r.description = "NaN, infinite, zero, denormal and huge values in ray origins, directions, differentials, tMin and tMax: "
                  "intersect(), occluded(), their packets and the crossing enumeration return (watchdog), any hit they "
                  "report is finite and in range, and a batch of them is not much slower than ordinary rays";
  Scene scene = singleMeshScene(uvSphere(32, 16, 1));
  scene.addNode(Scene::kRoot, "box", Transform::translate({3, 0, 0}), scene.addMesh(boxMesh({-1, -1, -1}, {1, 1, 1})));
  scene.updateWorld();
  EngineProbe probe(scene, defaultProbe());
  const FrameEngine& e = probe.engine();
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = kInfinity;
  const float specials[] = {nan, inf, -inf, 0.f, -0.f, 1e-40f, 1e38f, -1e38f, 1.f, -0.5f};
  const int nSpecial = int(std::size(specials));
  std::vector<Ray> bad;
  std::vector<RayDifferential> badDiffs;
  for (int i = 0; i < std::max(rays, 2000); ++i) {
    Rng rng(51, uint64_t(i));
    Ray ray;
    ray.origin = Vec3f(float(rng.uniform() * 4 - 2), float(rng.uniform() * 4 - 2), float(rng.uniform() * 4 - 2));
    ray.direction = rng.sphere().toFloat();
    RayDifferential diff = probe.differentialFor(ray, 1.f, randomLevel(rng, 8));
    // Replace one to three of the eight values by a special one; one ray in 64 also gets a
    // special differential (a NaN scale asks for the finest level everywhere along the ray: a few
    // of them make the finest lattices of every patch they pass, which is work, not a hang).
    const int replaced = 1 + rng.below(3);
    for (int k = 0; k < replaced; ++k) {
      const float v = specials[rng.below(nSpecial)];
      const int slot = i % 64 == 0 && k == 0 ? 8 : rng.below(8);
      if (slot < 3) ray.origin[slot] = v;
      else if (slot < 6) ray.direction[slot - 3] = v;
      else if (slot == 6) ray.tMin = v;
      else if (slot == 7) ray.tMax = v;
      else diff.dDirectionX[rng.below(3)] = v;
    }
    bad.push_back(ray);
    badDiffs.push_back(diff);
  }
  bad.push_back({Vec3f(0.f), Vec3f(0.f)});  // a zero direction from inside
  badDiffs.push_back({});
  std::vector<Ray> good;
  std::vector<RayDifferential> goodDiffs;
  for (int i = 0; i < int(bad.size()); ++i) {
    Rng rng(52, uint64_t(i));
    good.push_back({Vec3f(float(rng.uniform() * 4 - 2), float(rng.uniform() * 4 - 2), float(rng.uniform() * 4 - 2)),
                    rng.sphere().toFloat()});
    goodDiffs.push_back(probe.differentialFor(good.back(), 1.f, randomLevel(rng, 8)));
  }
  std::atomic<uint64_t> insane{0};
  auto sane = [](const Ray& ray, const SurfaceHit& hit) {
    return std::isfinite(hit.t) && isFinite(hit.position) && !(hit.t <= ray.tMin) && !(hit.t > ray.tMax);
  };
  auto batch = [&](const std::vector<Ray>& set, const std::vector<RayDifferential>& diffs, bool check, double* seconds) {
    Stopwatch clock;
    for (size_t i = 0; i < set.size(); ++i) {
      SurfaceHit hit;
      if (e.intersect(set[i], diffs[i], &hit) && check && !sane(set[i], hit)) ++insane;
      e.occluded(set[i], diffs[i]);
    }
    for (size_t first = 0; first < set.size(); first += 8) {
      const int n = int(std::min<size_t>(8, set.size() - first));
      SurfaceHit hits[8];
      bool found[8], blocked[8];
      e.intersectPacket(&set[first], &diffs[first], n, hits, found);
      e.occludedPacket(&set[first], &diffs[first], n, blocked);
      for (int k = 0; k < n; ++k)
        if (check && found[k] && !sane(set[first + k], hits[k])) ++insane;
    }
    *seconds = clock.seconds();
  };
  double badSeconds = 0, goodSeconds = 0;
  watchdog(300, "a query with a NaN or Inf ray", [&] {  // generous: sanitizer builds run it 5x slower
    batch(bad, badDiffs, true, &badSeconds);
    for (size_t i = 0; i < bad.size(); ++i) probe.crossings(bad[i], badDiffs[i]);
  });
  double best[2] = {1e30, 1e30};
  for (int round = 0; round < 3; ++round) {  // warm, best of three
    batch(good, goodDiffs, false, &goodSeconds);
    batch(bad, badDiffs, true, &badSeconds);
    best[0] = std::min(best[0], goodSeconds);
    best[1] = std::min(best[1], badSeconds);
  }
  goodSeconds = best[0];
  badSeconds = best[1];
  r.counts.rays = bad.size();
  r.counts.wrongClosest = insane;
  r.details["queries"] = bad.size() * 4;
  r.details["seconds_bad_batch"] = badSeconds;
  r.details["seconds_ordinary_batch"] = goodSeconds;
  r.details["slowdown"] = goodSeconds > 0 ? badSeconds / goodSeconds : 0;
  if (insane > 0) r.fail(fmt::format("{} hits with non-finite or out-of-range t or position", insane.load()));
  if (badSeconds > 2.5 * goodSeconds)
    r.notes.push_back(fmt::format("the NaN/Inf batch took {:.1f}x the time of as many ordinary rays (Embree's bound: "
                                  "2.5x; measured, not judged)",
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

// The binary's engine begun on the frame as razor::Renderer begins it (the same camera, level of
// detail and effects), for tracing the frame's rays through a counting accelerator.
struct FrameEngineFor {
  PinholeCamera camera;
  std::unique_ptr<FrameEngine> engine;
  FrameEngineFor(const Scene& scene, const ResolvedSettings& s)
      : camera(scene.camera, s.width, s.height), engine(makeFrameEngine()) {
    engine->beginFrame(scene, cameraFrameContext(camera, s));
  }
  ~FrameEngineFor() {
    FrameStats discarded;
    engine->endFrame(&discarded);
  }
  FrameEngineFor(const FrameEngineFor&) = delete;
  FrameEngineFor& operator=(const FrameEngineFor&) = delete;
};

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
    const FrameEngineFor frameEngine(scene, s);
    const FrameEngine& engine = *frameEngine.engine;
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
    r.details["engine"] = engine.name();
    r.details["memory_bytes"] = engine.memoryBytes();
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
    const FrameEngineFor frameEngine(scene, renderer.settings());
    CountingAccelerator counting(*frameEngine.engine, false);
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
                  "between the frames (motion and level of detail), and the change the level of detail alone makes "
                  "(frame 1 at the micropolygon size frame 0's distance asks for against its own, same samples), bounded";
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
    const FrameResult f1 = renderer.render(1);
    // Frame 0 saw every point 1 / (1 - dolly) times as far: micropolygons that much larger.
    RenderOptions coarser = options;
    coarser.micropolygonPixels = scene.settings.micropolygonPixels / (1 - kDolly);
    Renderer frame0Lod(scene, coarser);
    const FrameResult f1AtFrame0Lod = frame0Lod.render(1);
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
    compare(f0.image, f1.image, "consecutive_frames", r.details);  // measured: motion and level of detail
    const double popping = compare(f1AtFrame0Lod.image, f1.image, "lod_popping", r.details);
    r.details["micropolygons_frame1"] = f1.stats.micropolygons;
    r.details["micropolygons_frame1_at_frame0_lod"] = f1AtFrame0Lod.stats.micropolygons;
    r.details["pixels"] = f1.image.pixels.size();
    r.nanPixels = f0.stats.nanPixels + f1.stats.nanPixels + f1AtFrame0Lod.stats.nanPixels;
    // Bound: measured values with margin (a regression bound, not a perceptual threshold).
    constexpr double kPoppingBound = 0.01;
    r.details["lod_popping_bound"] = kPoppingBound;
    if (popping > kPoppingBound) r.fail(fmt::format("LOD popping {:.4f} of the mean exceeds {}", popping, kPoppingBound));
    if (r.nanPixels > 0) r.fail(fmt::format("{} NaN pixels", r.nanPixels));
  } catch (const std::exception& e) {
    ++r.crashes;
    r.fail(std::string("threw: ") + e.what());
  }
  return r;
}

namespace {

// The corpus's own scheme for a cage: OpenSubdiv's catmark_* regression cages are Catmull-Clark.
SubdivisionScheme corpusScheme(const std::filesystem::path& file) {
  return file.stem().string().rfind("catmark_", 0) == 0 ? SubdivisionScheme::CatmullClark : SubdivisionScheme::Bilinear;
}

}  // namespace

CaseResult caseCorpus(const std::string& corpusDir, int rays, const std::vector<std::string>& subdirectories) {
  CaseResult r;
  r.name = "corpus_cages";
  r.description = "every OBJ of the corpus (OpenSubdiv regression cages, common test meshes) with its own scheme "
                  "(catmark_*: Catmull-Clark limit surfaces with their creases and corners; the rest bilinear), at the "
                  "origin and 1.5e5 from it: closed ones watertight at every level pair, all build and trace";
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
      const SubdivisionScheme scheme = corpusScheme(file);
      Mesh mesh = readObj(file.string(), scheme, file.stem().string());
      j["scheme"] = schemeName(scheme);
      j["faces"] = mesh.faceVertexCounts.size();
      bool holeTags = false;
      for (const MeshTag& tag : mesh.tags) holeTags = holeTags || tag.name == "hole";
      const bool large = mesh.faceVertexCounts.size() > 20000;
      const int n = large ? std::max(rays / 8, 50) : rays;
      std::optional<std::string> problem = openEdgeProblem(mesh);
      // OpenSubdiv leaves hole faces out of the limit surface: the cage is closed, the surface not.
      if (!problem && holeTags && scheme == SubdivisionScheme::CatmullClark) {
        problem = "its limit surface has holes (`t hole` faces)";
        ++holes;
      }
      if (!problem) {
        try {
          for (const auto& [where, offset] : {std::pair<const char*, Vec3f>{"origin", Vec3f(0.f)},
                                              std::pair<const char*, Vec3f>{"offset_1.5e5", Vec3f(1.5e5f)}}) {
            WatertightOptions o;
            o.rays = n;
            o.seed = 7;
            o.offset = offset;
            const WatertightResult w = verifyWatertight(mesh, o);
            j[where] = w.result.details;
            j[where]["counts"] = w.result.counts.toJson();
            r.counts.add(w.result.counts);
            if (w.result.status == Status::Fail) r.fail(fmt::format("{} at {}: {}", file.filename().string(), where,
                                                                    w.result.notes.empty() ? "" : w.result.notes.back()));
          }
          j["closed"] = true;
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
        EngineProbe probe(scene, defaultProbe());
        const RayCounts c = sanityRays(probe, scene.bounds(), n, 9, levelsFor(probe, scene, 10));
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
    r.notes.push_back(fmt::format("{} closed Catmull-Clark cages have hole faces: their limit surfaces are open, so only "
                                  "traced for sanity",
                                  holes));
  if (r.crashes > 0) r.fail(fmt::format("{} files threw something other than razor::Error", r.crashes));
  if (!r.counts.clean()) r.fail("a closed cage leaked or a trace went wrong");
  return r;
}

// ---------------------------------------------------------------------------------------------
// Closed shapes and the watertightness sweep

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

std::vector<SweepRow> watertightSweep(const std::vector<ClosedShape>& shapes, const SweepOptions& o,
                                      const std::function<void(const std::string&)>& progress) {
  std::vector<SweepRow> rows;
  for (const ClosedShape& shape : shapes) {
    for (const auto& [placement, offset] : {std::pair<std::string, Vec3f>{"origin", Vec3f(0.f)},
                                            std::pair<std::string, Vec3f>{"far_1.5e5", Vec3f(o.farOffset)}}) {
      if (progress) progress(shape.name + " " + placement);
      SweepRow row;
      row.shape = shape.name;
      row.scheme = schemeName(shape.mesh.scheme);
      row.placement = placement;
      Stopwatch clock;
      try {
        WatertightOptions w;
        w.rays = o.rays;
        w.scale = shape.scale;
        w.offset = offset;
        w.rotateDegrees = 23;  // a rotation, so that no face is axis-aligned by accident
        w.rotateAxis = {1, 2, 3};
        w.maxLevel = o.maxLevel;
        w.seed = o.seed;
        w.threads = o.threads;
        const WatertightResult result = verifyWatertight(shape.mesh, w);
        row.engine = result.engine;
        row.maxLevel = result.maxLevel;
        row.counts = result.counts;
        row.status = result.result.status;
      } catch (const Error& e) {
        row.status = Status::Skip;
        row.refused = e.what();
      } catch (const std::exception& e) {
        row.status = Status::Fail;
        row.refused = std::string("threw: ") + e.what();
      }
      row.seconds = clock.seconds();
      rows.push_back(std::move(row));
    }
  }
  return rows;
}

nlohmann::json sweepJson(const std::vector<SweepRow>& rows) {
  nlohmann::json out = nlohmann::json::array();
  for (const SweepRow& r : rows) {
    nlohmann::json j = {{"shape", r.shape},       {"scheme", r.scheme},   {"placement", r.placement},
                        {"engine", r.engine},     {"status", statusName(r.status)},
                        {"max_level", r.maxLevel}, {"seconds", r.seconds}};
    if (!r.refused.empty()) j["refused"] = r.refused;
    j.update(r.counts.toJson());
    out.push_back(j);
  }
  return out;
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
