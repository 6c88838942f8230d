// The hard cases (issues 7 and 14): every numerical and bad-input case we know to break ray
// tracers, each a function that builds its own geometry, runs it through the binary's own engine
// (EngineProbe) and counts what went wrong in a CaseResult. Geometry cases (shared vertices,
// grazing, scales, tiny, degenerate, duplicated, NaN/Inf rays): cases_geometry.cpp; rendering
// cases (acne, light leaks, NaN/Inf geometry, temporal stability): cases_rendering.cpp; the
// corpus: cases_corpus.cpp. The suite that runs them by name: suite.h.
#pragma once

#include <cstdint>
#include <exception>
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
  // Counts a build or query that threw where it must not, and fails the case naming it (and
  // the step, when given).
  void crashed(const std::exception& e, const char* step = nullptr);
};

// ---------------------------------------------------------------------------------------------
// The cases (each generates its geometry; `rays` scales the work)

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


}  // namespace razor::verify
