// The hard-case suite (issues 7 and 14): every numerical and bad-input case we know to break
// ray tracers, as reusable functions that build their own geometry, run it through the
// binary's own engine (EngineProbe: makeFrameEngine, so `razor verify` in any variant's binary
// verifies that variant's engine: in `full` the lazy multi-scale kD-tree, geomorphs, packets and
// Catmull-Clark limit surfaces) and count what went wrong (engine_probe.h says how, and defines
// misses, double hits, winding errors and wrong closest hits). The tests (verify_test.cpp) assert
// on the counts; `razor verify` prints them for a user's own meshes; `razor verify all` writes them
// to the robustness report.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "razor/scene/scene.h"
#include "razor/verify/engine_probe.h"

namespace razor::verify {

// ---------------------------------------------------------------------------------------------
// Counts and results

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

// ---------------------------------------------------------------------------------------------
// Topology

// Why the mesh is not closed (an edge not used by exactly two faces, naming the edge, its
// vertices and faces), or nullopt when it is.
std::optional<std::string> openEdgeProblem(const Mesh& mesh);
// Per face +1 or -1 so that every face, flipped by it, is wound counter-clockwise seen from
// outside (each connected part oriented by the sign of its enclosed volume). Throws
// razor::Error when the mesh is not closed, cannot be oriented, or encloses no volume.
std::vector<int> outwardFaceSense(const Mesh& mesh);
// The mesh with every face wound outward (outwardFaceSense; texture coordinates follow), so that
// every engine's triangles, wound like their faces, have outward normals by the right-hand rule.
Mesh orientedOutward(const Mesh& mesh);
// +1, or -1 where `toWorld` mirrors (a negative determinant turns the winding inward).
int orientationOf(const Transform& toWorld);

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
  Vec3f rotateAxis{0, 0, 1};
  float rotateDegrees = 0;
  int maxLevel = -1;  // the finest level pair's fine level; -1: the finest affordable (at most 256 cells per patch side)
  uint64_t seed = 1;
  int threads = 2;
  ProbeOptions probe;  // which engine and its tessellation settings
};

struct WatertightResult {
  CaseResult result;  // counts over all rays; details per level pair, single rays and packets
  std::string engine;
  int maxLevel = 0;
  LevelCounts counts;
};

// Lines through the closed mesh (placed under scale, rotation and offset, its faces wound
// outward) and rays from inside along them, through the binary's engine at every level pair
// from 0 to maxLevel (engine_probe.h: runWatertightExperiment), traced with the mesh's own
// scheme (Catmull-Clark meshes as their limit surfaces). Throws razor::Error when the mesh is not
// closed or cannot be oriented, and when single precision cannot hold the shape at that scale
// and offset (naming the coordinate, its spacing and the finest edge).
WatertightResult verifyWatertight(const Mesh& mesh, const WatertightOptions& options);

// ---------------------------------------------------------------------------------------------
// The hard cases (each generates its geometry; `rays` scales the work)

// Rays exactly through shared vertices, edges and cell diagonals of fans and planes (dyadic
// coordinates, so the rays are exact), and nearly through them: one crossing each.
CaseResult caseSharedVerticesAndEdges(int rays);
// Rays grazing the faces of a closed box from just inside (per depth below the face), aimed
// from inside at its edges and corners, and lying in a face's plane.
CaseResult caseGrazingBox(int rays);
// A UV sphere at scale `scale` and offset: lines and rays from inside at every level pair, and
// rays spawned off hits on its outside as the integrator spawns them (convex: none may be
// blocked) and into it (none may stop on the surface it leaves).
CaseResult caseScale(const std::string& name, float scale, Vec3f offset, int rays);
// 1e-4 micropolygons hit at their centroids along the axis from up to 1e6 away (the hit must
// lie in that micro-triangle) and obliquely from nearby.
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
// Two frames of a displaced sphere with the camera dollying 2%: the change between frames, and
// the image change a 2% change of the level of detail alone makes (geomorphs: small), bounded.
CaseResult caseTemporalStability();
// Every OBJ cage of the `subdirectories` of `corpusDir` with its own scheme (catmark_*: Catmull-
// Clark limit surfaces, creases and all; the rest bilinear), at the origin and 1.5e5 from it:
// closed ones must be watertight, all must build and trace without crashing.
CaseResult caseCorpus(const std::string& corpusDir, int rays,
                      const std::vector<std::string>& subdirectories = {"opensubdiv", "meshes"});

// ---------------------------------------------------------------------------------------------
// The watertightness sweep (`razor verify sweep`, `make robustness`)

// A closed shape to sweep: its mesh (with its scheme) and the scale it is placed at.
struct ClosedShape {
  std::string name;
  Mesh mesh;
  float scale = 1;
};
// Procedural closed shapes that break tracers: a 64-valent pole, thin, tiny, nested, n-gon
// faces, and Catmull-Clark limit surfaces with creases (a creased cube, a twisted torus).
std::vector<ClosedShape> closedShapes();
// Every closed, orientable cage of the corpus with its own scheme (catmark_*: Catmull-Clark);
// the others are named in `skipped` with the reason (open, holes, not orientable).
std::vector<ClosedShape> corpusClosedShapes(const std::string& corpusDir, std::vector<std::string>* skipped);

struct SweepOptions {
  int rays = 100000;      // per shape and placement, single rays (as many again in packets)
  int maxLevel = -1;      // -1: each shape's finest affordable level
  float farOffset = 1.5e5f;
  uint64_t seed = 1;
  int threads = 2;
};
struct SweepRow {
  std::string shape, scheme, placement, engine;
  int maxLevel = 0;
  LevelCounts counts;
  Status status = Status::Pass;
  std::string refused;  // why the shape was not verified (Skip), e.g. float cannot hold it
  double seconds = 0;
};
// verifyWatertight of every shape at the origin and `farOffset` from it along (1, 1, 1), rotated
// 23 degrees about (1, 2, 3).
std::vector<SweepRow> watertightSweep(const std::vector<ClosedShape>& shapes, const SweepOptions& options,
                                      const std::function<void(const std::string&)>& progress = {});
nlohmann::json sweepJson(const std::vector<SweepRow>& rows);

struct SuiteOptions {
  int rays = 4000;          // per ray experiment (per closed shape and placement)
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
