// Internal to razor/verify/: the tools the hard cases, the watertightness check and the shape
// catalogue share (a watchdog, flush-to-zero, parallel ray counts, beams with a chosen level,
// exact rays through dyadic targets). Not part of the verifier's interface (verify.h).
#pragma once

#include <pmmintrin.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>
#include <xmmintrin.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "razor/geometry/levels.h"
#include "razor/scene/scene.h"
#include "razor/verify/cases.h"
#include "razor/verify/engine_probe.h"
#include "razor/verify/sampling.h"

namespace razor::verify {

// The determinant of the transform's linear part, in double.
double linearDeterminant(const Transform& t);

// Runs `work` on its own thread and waits at most `seconds` for it. A hang ends the process
// (exit 124, with a message naming `what`): the stuck thread still uses the caller's data, so
// returning to the caller would leave it on freed memory.
void watchdog(double seconds, const char* what, std::function<void()> work);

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

inline bool sameT(float a, float b) { return std::abs(a - b) <= 1e-6f * std::max(std::abs(a), std::abs(b)); }

inline uint64_t edgeKey(int a, int b) { return (uint64_t(uint32_t(std::min(a, b))) << 32) | uint32_t(std::max(a, b)); }

// The fan triangles of every face (as Mesh::finalize fans them), with their face.
struct FanTriangle {
  int v[3];
  int face;
};
std::vector<FanTriangle> fanTriangles(const Mesh& mesh);

// A finalised mesh of the given faces (each a vertex loop).
Mesh meshFrom(const std::string& name, std::vector<Vec3f> positions, std::vector<std::vector<int>> faces);

// The probe options every case starts from.
ProbeOptions defaultProbe(int threads = 2);

// A ray from `origin` along `direction` (made unit) whose beam asks for `level` at distance `t`.
LineRay beam(const EngineProbe& probe, Vec3f origin, Vec3f direction, float t, float level);

// A ray through `target` whose beam asks for `level` there (direction not normalised: exact
// dyadic rays keep their bits).
LineRay exactBeam(const EngineProbe& probe, Ray ray, float tTarget, float level);

// The levels the rays of a case spread over: 0 to the finest affordable (at most 1024 cells per
// patch side), at most `cap`.
int levelsFor(const EngineProbe& probe, const Scene& scene, int cap = kMaxLevels - 1);

// A level drawn uniformly in [0, maxLevel).
inline float randomLevel(Rng& rng, int maxLevel) { return float(rng.uniform() * maxLevel); }

void addCounts(CaseResult* r, const std::string& key, const LevelCounts& c);

// Random rays through the scene's bounds: every query returns, every hit is finite and in range,
// single rays and packets agree (as wrongClosest).
RayCounts sanityRays(const EngineProbe& probe, const Bounds3f& box, int rays, uint64_t seed, int maxLevel);

// A ray that passes exactly through `target`: direction (a/8, b/8, -1), origin target - 4 d,
// all exact in binary for the dyadic coordinates the cases use.
Ray exactRayThrough(Vec3f target, int a, int b, float sign = 1);

// Points of the traced surface to aim at exactly: the vertices, edge midpoints and diagonal
// midpoints of the micro-triangles that rays straight down at random interior points meet, at
// levels up to maxLevel; keeps those `interior` accepts (the surface's border is no shared edge).
std::vector<std::pair<Vec3f, float>> surfaceTargets(const EngineProbe& probe, const Bounds3f& box, int scouts, int maxLevel,
                                                    const std::function<bool(Vec3f)>& interior);

// A fan of triangles with dyadic coordinates: rim vertices on the square [-1, 1]^2 every 1/2,
// the centre at height `apex` (0: a flat fan; 0.5: a cone).
Mesh dyadicFan(float apex);

// The corpus's own scheme for a cage: OpenSubdiv's catmark_* regression cages are Catmull-Clark.
SubdivisionScheme corpusScheme(const std::filesystem::path& file);

}  // namespace razor::verify
