#include "razor/verify/case_tools.h"

#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <mutex>
#include <thread>

#include <fmt/format.h>

#include "razor/core/error.h"
#include "razor/verify/sampling.h"
#include "razor/verify/shapes.h"

namespace razor::verify {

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


ProbeOptions defaultProbe(int threads) {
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
int levelsFor(const EngineProbe& probe, const Scene& scene, int cap) {
  return std::min(cap, finestAffordableLevel(scene, probe.e0(), probe.micropolygonPixels()));
}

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


// A ray that passes exactly through `target`: direction (a/8, b/8, -1), origin target - 4 d,
// all exact in binary for the dyadic coordinates the cases use.
Ray exactRayThrough(Vec3f target, int a, int b, float sign) {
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


// The corpus's own scheme for a cage: OpenSubdiv's catmark_* regression cages are Catmull-Clark.
SubdivisionScheme corpusScheme(const std::filesystem::path& file) {
  return file.stem().string().rfind("catmark_", 0) == 0 ? SubdivisionScheme::CatmullClark : SubdivisionScheme::Bilinear;
}

}  // namespace razor::verify
