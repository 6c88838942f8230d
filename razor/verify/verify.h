// The hard-case suite (issue 7): every numerical and bad-input case we know to break ray
// tracers, as reusable functions that build their own geometry, run it through the frame's
// engine (GridKdTree: tessellation, grid BVHs, kD-tree, watertight triangles) and count what
// went wrong. The tests (verify_test.cpp) assert on the counts; `razor verify` prints them for a
// user's own meshes; `razor verify all` writes them to the robustness report.
//
// Words used throughout:
// - miss: a closest-hit query finds nothing where the geometry must be hit (a ray from inside a
//   closed mesh, a ray aimed at a micropolygon).
// - double hit: distinct micro-triangles cross the ray at the same t (relative 1e-6) more often
//   than the surface does there: their senses (leaving +1, entering -1) sum to 2 or more in
//   magnitude, where the mesh crosses the ray once. A fold made by rounding vertices, which
//   meets the ray as leaving, entering, leaving at one t, sums to 1 and is not a double hit.
// - winding error: from a point inside a closed, consistently oriented surface, the leaving
//   crossings minus the entering crossings along a ray must be exactly 1; anything else means
//   the ray slipped through a crack or crossed some surface twice.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "razor/accel/grid_kdtree.h"
#include "razor/scene/scene.h"

namespace razor::verify {

// ---------------------------------------------------------------------------------------------
// Counts and results

struct RayCounts {
  uint64_t rays = 0;
  uint64_t misses = 0;          // closest hit found nothing where something must be hit
  uint64_t doubleHits = 0;      // rays with a double hit (see above)
  uint64_t windingErrors = 0;   // rays whose signed crossing count is not the expected one
  uint64_t occludedMisses = 0;  // occluded() said free where the geometry must block
  uint64_t wrongClosest = 0;    // the closest hit is not the nearest crossing (or wrong cell)
  void add(const RayCounts& o);
  bool clean() const { return misses == 0 && doubleHits == 0 && windingErrors == 0 && occludedMisses == 0 && wrongClosest == 0; }
  nlohmann::json toJson() const;
};

enum class Status { Pass, Fail, Skip };
const char* statusName(Status s);

// One hard case: what it checks, its ray counts, and anything else it measured.
struct CaseResult {
  std::string name;
  std::string description;
  Status status = Status::Pass;
  RayCounts counts;
  uint64_t nanPixels = 0;
  uint64_t crashes = 0;        // builds or queries that threw where they must not
  nlohmann::json details = nlohmann::json::object();
  std::vector<std::string> notes;  // what is weak or skipped, said plainly
  nlohmann::json toJson() const;
  // Fails the case with a reason (kept in notes).
  void fail(const std::string& why);
};

// ---------------------------------------------------------------------------------------------
// Geometry the cases generate (object space; every face wound counter-clockwise seen from
// outside, i.e. normals by the right-hand rule point out)

// A UV sphere of `segments` longitudes and `rings` latitude bands: quads, with triangle fans
// at the poles (stored as faces of 3 vertices).
Mesh uvSphere(int segments, int rings, float radius, const std::string& name = "sphere");
// A closed axis-aligned box of six quads.
Mesh boxMesh(Vec3f lower, Vec3f upper, const std::string& name = "box");
// An n x n grid of quads over [-size/2, size/2]^2 in z = 0, facing +z.
Mesh planeMesh(int n, float size, const std::string& name = "plane");
// `n` triangles around a centre vertex (vertex 0) at the origin in z = 0, radius `radius`.
Mesh fanMesh(int n, float radius, const std::string& name = "fan");
// A closed square pyramid whose apex (vertex 4) is shared by four triangles.
Mesh pyramidMesh(const std::string& name = "pyramid");

// A scene holding `mesh` once under `toWorld`, one diffuse material, world data up to date.
Scene singleMeshScene(Mesh mesh, const Transform& toWorld = {});
// Build settings with one world-space micropolygon edge target everywhere.
GridBuildSettings constantEdge(float edge);

// ---------------------------------------------------------------------------------------------
// Topology

// Why the mesh is not closed (an edge not used by exactly two faces, naming the edge, its
// vertices and faces), or nullopt when it is.
std::optional<std::string> openEdgeProblem(const Mesh& mesh);
// Per face +1 or -1 so that every face, flipped by it, is wound counter-clockwise seen from
// outside (each connected part oriented by the sign of its enclosed volume). Throws
// razor::Error when the mesh is not closed, cannot be oriented, or encloses no volume.
std::vector<int> outwardFaceSense(const Mesh& mesh);
// Per base patch of the frame (Grid::basePatch order: nodes in order, then each mesh's
// patches), the outward sense of its lattice winding in world space; meshes without an entry
// in `faceSense` (an empty vector) get 0, unknown.
std::vector<int> patchSenses(const Scene& scene, const std::vector<std::vector<int>>& faceSense);

// ---------------------------------------------------------------------------------------------
// Probing the engine

// One crossing of a ray with a micro-triangle, as the engine's own triangle test reports it.
struct Crossing {
  float t;
  uint32_t grid;
  uint16_t cellU, cellV;
  uint8_t triangle;
  int sense;  // +1 leaving, -1 entering the outward-oriented surface, 0 when unknown
};

// Every crossing along the ray in (ray.tMin, ray.tMax), sorted by t: the engine's kD-tree
// walks the ray with an unbounded limit and every micro-triangle of each grid it reaches is
// tested with the engine's watertight test. `patchSense` (optional, indexed like
// Grid::basePatch) orients each base patch outward: +1 when its lattice winding points out.
std::vector<Crossing> allCrossings(const GridKdTree& engine, const Ray& ray,
                                   const std::vector<int>* patchSense = nullptr);
// The engine's closest hit with its grid, cell and triangle (GridKdTree::intersect's own walk,
// which hides them).
GridHit closestGridHit(const GridKdTree& engine, const Ray& ray);
// Double hits among sorted crossings: in each cluster of crossings within relative 1e-6 of each
// other, |sum of senses| - 1 (or the extra crossings, where senses are unknown).
int countDoubles(const std::vector<Crossing>& crossings);

// Warnings for geometry no renderer can trace: nodes whose world transform or bounds are not
// finite (e.g. scale 1e30 under scale 1e30), meshes with non-finite positions after
// deformation. Empty when all is well.
std::vector<std::string> geometryWarnings(const Scene& scene);

// ---------------------------------------------------------------------------------------------
// The user-facing watertightness check (`razor verify watertight`)

struct WatertightOptions {
  int rays = 10000;
  Vec3f offset{0.f};
  float scale = 1;
  float edge = 0;  // world-space micropolygon edge; 0: 1/16 of the world bounding box diagonal
  uint64_t seed = 1;
};

struct WatertightResult {
  CaseResult result;      // counts over all rays; details per ray kind
  float edge = 0;         // the edge target used
  uint64_t grids = 0, micropolygons = 0;
  std::string insideMethod;  // how inside points were found
};

// Shoots rays from points inside the closed mesh (placed at `offset`, scaled by `scale`),
// traced as its bilinear cage whatever its scheme (the inside points and face orientation are
// the cage's; a Catmull-Clark limit surface lies inside its cage, so it needs its own sampler):
// a third in random directions, a third aimed at micro-vertices and a third at the midpoints of
// micro-edges of the tessellation. Throws razor::Error when the mesh is not closed, cannot be
// oriented, or no point inside it can be found.
WatertightResult verifyWatertight(const Mesh& mesh, const WatertightOptions& options);

// ---------------------------------------------------------------------------------------------
// The hard cases (each generates its geometry; `rays` scales the work)

// Rays exactly through shared vertices, edges and cell diagonals of fans and planes (dyadic
// coordinates, so the rays are exact), and nearly through them: one crossing each.
CaseResult caseSharedVerticesAndEdges(int rays);
// Rays grazing the faces of a closed box from just inside (per depth below the face), aimed
// from inside at its edges and corners, and lying in a face's plane.
CaseResult caseGrazingBox(int rays);
// A UV sphere at scale `scale` and offset: rays from inside, and shadow rays spawned from hits
// on its outside (a convex object: none may be blocked).
CaseResult caseScale(const std::string& name, float scale, Vec3f offset, int rays);
// 1e-4 micropolygons hit at their centroids along the axis from up to 1e6 away (the grid,
// cell and triangle must match) and obliquely from nearby.
CaseResult caseTinyMicropolygons(int rays);
// Collapsed edges, zero-area, bow-tie, denormal and huge patches, coincident vertices: build,
// trace and render without a crash, a non-finite hit or a NaN pixel.
CaseResult caseDegeneratePatches(int rays);
// A closed sphere three times over (two coincident, one shifted by 1e-6).
CaseResult caseDuplicatedGeometry(int rays);
// NaN, Inf, zero, denormal and huge ray components, under a watchdog (a hang exits with 124).
CaseResult caseNanInfRays(int rays);
// Non-finite OBJ vertices (refused by the reader) and transforms that overflow (scale 1e30
// under 1e30: harmless to the rest of the image, reported by geometryWarnings()).
CaseResult caseNanInfGeometry();
// A convex sphere under a large quad light and a sky at `scale`: no occlusion ray may be
// blocked, and razor::Renderer's image must equal the unoccluded estimate sample for sample.
CaseResult caseShadowAcne(float scale);
// A plane under a quad light with a blocker between them at scale `scale`: every shadow ray
// from the viewed part of the plane must be blocked (no light leak).
CaseResult caseLightLeak(float scale);
// Two frames of a displaced sphere with the camera dollying 2%: the LOD popping, bounded.
CaseResult caseTemporalStability();
// Every OBJ cage of the `subdirectories` of `corpusDir` read as a bilinear mesh: closed ones
// must be watertight, all must build and trace without crashing.
CaseResult caseCorpus(const std::string& corpusDir, int rays,
                      const std::vector<std::string>& subdirectories = {"opensubdiv", "meshes"});

struct SuiteOptions {
  int rays = 4000;          // per ray experiment
  std::string corpusDir;    // empty: the corpus case is skipped
  std::vector<std::string> only;  // case names to run; empty: all
};
// The names of the cases runAll runs, in order.
std::vector<std::string> caseNames();
// Runs every case in order; `progress` (optional) is told each case's name before it runs.
std::vector<CaseResult> runAll(const SuiteOptions& options,
                               const std::function<void(const std::string&)>& progress = {});
nlohmann::json suiteJson(const std::vector<CaseResult>& results);
std::string suiteTable(const std::vector<CaseResult>& results);

}  // namespace razor::verify
