// The verifier's view of the renderer's engine (issue 14): the binary's own FrameEngine
// (makeFrameEngine: in `full` the lazy merged multi-scale kD-tree, geomorphed level pairs, ray
// packets and Catmull-Clark limit surfaces; in any other variant's binary that variant's engine,
// the Embree tracer's included) built over a test scene, shot with rays whose differentials ask
// for chosen levels of detail, and judged by what it says it crossed.
//
// The judgement needs no point known to lie inside the traced surface (whose blend of two levels
// changes from ray to ray): it shoots whole lines from outside the shape. Along a line every
// closed, consistently oriented surface is entered as often as it is left, and never left more
// often than entered so far (depth >= 0), whatever the shape: thin, nested, creased or tiny. The
// engine's own enumeration of the crossings its closest-hit query weighs (FrameEngine::
// crossings) gives the senses; the closest-hit and any-hit queries, single rays and packets,
// must agree with it bit for bit. Then rays start inside along the same line (at the midpoint
// between an entry and the next crossing, once as tMin and once as a rounded origin), where the
// surface must be found again.
//
// Words used throughout:
// - miss: the closest-hit query finds nothing where the enumeration (or the aim) says the ray
//   crosses the surface, or a ray from inside finds no way out.
// - double hit: within one level-of-detail window (one level pair, one watertight blend),
//   crossings at the same t (relative 1e-6) whose senses sum to 2 or more in magnitude: a ray
//   counted twice through a shared edge or vertex. (Two windows' blends near their shared
//   boundary are two surfaces by design; the closest of them wins.)
// - winding error: the line's senses break depth >= 0 or do not return to depth 0 (a crack let
//   the ray through, or it crossed a surface twice), or the closest hit faces the wrong way.
// - wrong closest: the closest hit is not the nearest enumerated crossing (to 1e-6 of t: the
//   triangle test may order two crossings an ulp apart either way; farther, traversal culled it),
//   is not finite, or a packet's answer differs from the single ray's.
// - occluded miss: the any-hit query says free where the surface is crossed.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "razor/accel/frame_engine.h"
#include "razor/scene/scene.h"

namespace razor::verify {

struct RayCounts {
  uint64_t rays = 0;
  uint64_t misses = 0;
  uint64_t doubleHits = 0;
  uint64_t windingErrors = 0;
  uint64_t occludedMisses = 0;
  uint64_t wrongClosest = 0;
  void add(const RayCounts& o);
  bool clean() const { return misses == 0 && doubleHits == 0 && windingErrors == 0 && occludedMisses == 0 && wrongClosest == 0; }
  nlohmann::json toJson() const;
};

// Counts per level pair (key: the fine level f of the pair (f - 1, f); -1 for engines without
// levels), for single rays and for the same rays in packets. Every ray drawn is shot; the rays
// from inside a line are derived where its chord leaves room for a float origin strictly inside,
// and the ones that could not be placed are counted here (a line grazing a vertex or a silhouette
// crosses a sliver thinner than an ulp).
struct LevelCounts {
  std::map<int, RayCounts> scalar, packets;
  uint64_t insideNotPlaced = 0;
  std::map<std::string, uint64_t> insideNotPlacedBecause;
  // Rays that met one surface crossing at both levels of a window overlap: the blend of pair l
  // just before the boundary and that of pair l + 1 just after it, both the same way (two
  // entries or two exits in a row). The per-vertex geomorph makes the pairs meet at the boundary
  // only where the triangle's vertices all lie in one pair's clamped range; a beam whose level
  // changes by a whole level across one coarse triangle sees them apart (the paper: "no
  // guarantees" across levels). The closest hit takes the nearer, so rendering never sees both;
  // the line counts them as one crossing and they are reported here, not hidden.
  uint64_t seenAtTwoLevels = 0;
  void add(const LevelCounts& o);
  RayCounts scalarTotal() const;
  RayCounts packetTotal() const;
  RayCounts total() const;  // scalar and packets together
  bool clean() const { return total().clean(); }
  nlohmann::json toJson() const;
};

struct ProbeOptions {
  float micropolygonPixels = 1;  // m: the engine's micropolygon edge in units of a ray's scale
  int threads = 1;               // for the engine's build
  int packetWidth = 0;           // 0: the variant's
  // Pre-tessellating engines (the Embree tracer) tessellate every patch at this level's edge,
  // E_0 / (m 2^level), instead of asking the rays.
  int eagerLevel = 6;
  // Which engine: the binary's own when empty (makeFrameEngine).
  std::function<std::unique_ptr<FrameEngine>()> makeEngine;
};

// The engine of one frame over `scene` (animated to frame 0, world data up to date).
class EngineProbe {
 public:
  EngineProbe(const Scene& scene, const ProbeOptions& options);
  ~EngineProbe();
  EngineProbe(const EngineProbe&) = delete;
  EngineProbe& operator=(const EngineProbe&) = delete;

  const FrameEngine& engine() const { return *engine_; }
  const char* engineName() const { return engine_->name(); }
  // E_0, the multiresolution engine's level-0 edge threshold (the scene's diagonal).
  float e0() const { return e0_; }
  // The scene's world bounds.
  Bounds3f bounds() const { return scene_.bounds(); }
  float micropolygonPixels() const { return options_.micropolygonPixels; }
  // Whether the engine enumerates its crossings (all of Razor's and Embree's do).
  bool enumerates() const { return enumerates_; }

  // The differentials of a pinhole at the ray's origin whose continuous level at distance `t`
  // is `level` (the scale there E_0 / (m 2^level)); the ray's direction must be unit length.
  // `finestLevel` (>= 0) floors the beam's scale at that level's, so that the ray never asks
  // for a finer one near its origin (a pinhole's beam is a point there).
  RayDifferential differentialFor(const Ray& ray, float t, float level, int finestLevel = -1) const;

  // Every crossing the engine's closest-hit query weighs for the ray, sorted by t, each
  // micro-triangle once per window.
  std::vector<SurfaceCrossing> crossings(const Ray& ray, const RayDifferential& diff) const;

  // Bytes the frame holds so far (what the rays made).
  size_t memoryBytes() const { return engine_->memoryBytes(); }
  // Ends the frame and returns its statistics (micropolygons, lattices per level).
  EngineStats finish();

 private:
  const Scene& scene_;
  ProbeOptions options_;
  std::unique_ptr<FrameEngine> engine_;
  float e0_ = 1;
  bool enumerates_ = false;
  bool finished_ = false;
};

// +1 where the ray enters the outward-oriented surface, -1 where it leaves, 0 edge-on.
// `orientation` is +1 when the crossing's winding normal points out of the solid (a mirroring
// transform makes it -1).
int crossingSense(const SurfaceCrossing& x, Vec3f direction, int orientation);

// The judgement of a line from outside on its enumerated crossings alone (checkLines applies it
// before shooting): the seen crossings (each window's inside its own segment, a handover moved
// within an overlap where one crossing was met at both levels) are those of closed surfaces.
bool lineSeesClosedSurfaces(const std::vector<SurfaceCrossing>& x, Vec3f direction, int orientation,
                            uint64_t* seenAtTwoLevels = nullptr);

// A ray to check: its line from outside the shape (tMin 0, origin outside every surface) and the
// level it was aimed at (the bucket for a miss that crossed nothing).
struct LineRay {
  Ray ray;
  RayDifferential diff;
  float targetLevel = 0;
  bool mustCross = false;  // aimed at a point of the traced surface, not grazing it
};

// Checks lines from outside and the rays from inside along them; all rays in `lines` are shot
// as single rays and again as packets (in the order given, `packetSize` rays at a time: give
// coherent neighbours next to each other).
struct LineCheckOptions {
  int orientation = 1;
  int packetSize = 8;
  bool insideRays = true;
  // Double hits where the geometry is duplicated on purpose are reported, not counted.
  bool doublesExpected = false;
};
LevelCounts checkLines(const EngineProbe& probe, const std::vector<LineRay>& lines, const LineCheckOptions& options);

// Lines through an open surface that crosses each of them once (a plane, a fan): exactly one
// crossing is seen, none twice within a window, and the queries agree with it.
LevelCounts checkCrossedOnce(const EngineProbe& probe, const std::vector<LineRay>& lines, const LineCheckOptions& options);

// Rays from an origin known to lie inside the solid at `depth` (1: inside one closed surface):
// the closest hit exists, is the nearest enumerated crossing and leaves; the signed crossings
// ahead sum to -depth; the any-hit query is blocked. Single rays and packets.
LevelCounts checkFromInside(const EngineProbe& probe, const std::vector<LineRay>& rays, int depth,
                            const LineCheckOptions& options);

// The closed-shape experiment: about `rays` rays, lines and the rays from inside along them,
// through `scene`'s closed surfaces, spread over the fine levels [0, maxLevel] (each level its
// own frame, so memory stays bounded). Each bundle: a scout line from outside at a point of the
// cage (area-weighted), then, from the same origin like a block of camera rays, lines at the
// vertices, edge midpoints, centroid and a random point of the micro-triangle the scout met
// (the traced surface's own vertices and edges, blended for that ray), each at the scout's level.
struct WatertightExperiment {
  int rays = 10000;
  int maxLevel = 8;
  uint64_t seed = 1;
  int orientation = 1;
  // Lattice cells per frame the aims may make, at most (estimated): finer levels aim into a
  // smaller part of the surface from a narrower cone. 0: no bound.
  double cellBudget = 3e6;
  // Bytes one frame may hold (lattices the rays made) before it ends and a new one starts for
  // the next bundles; 0: no bound.
  size_t memoryBudgetBytes = size_t(1) << 30;
  ProbeOptions probe;
};
struct WatertightReport {
  LevelCounts counts;
  std::string engine;
  nlohmann::json perLevel = nlohmann::json::array();  // micropolygons, memory, focus per level band
};
WatertightReport runWatertightExperiment(const Scene& scene, const WatertightExperiment& experiment);

// Lattice cells a multiresolution engine makes at `level` over every patch of the scene (each
// cage face's longest world-space edge over the level's edge E_0 / (m 2^level), at most 1024 per
// side; n-gons as n quads of half the size): the estimate that sizes the experiment's aims.
double estimatedCells(const Scene& scene, float e0, float micropolygonPixels, int level);

// The finest level at which no patch's lattice exceeds `maxCellsPerSide` cells per side.
int finestAffordableLevel(const Scene& scene, float e0, float micropolygonPixels, int maxCellsPerSide = 256);

}  // namespace razor::verify
