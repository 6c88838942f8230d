// Internal to the Catmull-Clark system (catmull_clark.cpp builds, catmull_clark_evaluate.cpp
// evaluates, catmull_clark_tessellate.cpp tessellates): CatmullClarkMesh's per-face and
// per-curve records and its OpenSubdiv objects. Not for other files.
#pragma once

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <set>
#include <utility>

#include <opensubdiv/bfr/refinerSurfaceFactory.h>
#include <opensubdiv/bfr/surface.h>
#include <opensubdiv/far/error.h>
#include <opensubdiv/far/patchMap.h>
#include <opensubdiv/far/patchTable.h>
#include <opensubdiv/far/patchTableFactory.h>
#include <opensubdiv/far/primvarRefiner.h>
#include <opensubdiv/far/ptexIndices.h>
#include <opensubdiv/far/topologyDescriptor.h>
#include <opensubdiv/far/topologyRefinerFactory.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "razor/geometry/catmull_clark.h"

namespace razor {

namespace Far = OpenSubdiv::Far;
namespace Bfr = OpenSubdiv::Bfr;
namespace Sdc = OpenSubdiv::Sdc;

static_assert(sizeof(Vec3f) == 3 * sizeof(float) && sizeof(Vec2f) == 2 * sizeof(float));

struct CatmullClarkMesh::FaceData {
  Bfr::Surface<float> surface;
  Bfr::Surface<float> uvSurface;  // valid when the mesh has uvs
  Bfr::Parameterization param;
  int size = 0;
  int firstPatch = -1;
  int firstSpoke = -1;  // curve index of spoke 0 (n-gons)
  bool far = false;     // evaluated through the Far fallback (see FarFallback)
  int bezier = -1;      // regular faces: the first of their 16 points in bezier_
  std::vector<int> farPoints;  // the fallback's points that this face's patches use
  uint32_t pointOffset = 0;    // into patchPoints_, in points
  uint32_t uvPointOffset = 0;  // into uvPatchPoints_, in points
};

struct CatmullClarkMesh::CurveData {
  int v0 = -1, v1 = -1;       // a cage edge's end vertices (its direction)
  int ownerFace = -1;         // the face that evaluates the curve's interior points
  int ownerEdge = -1;         // the owner's local edge (cage edge) or spoke index
  bool ownerReversed = false; // the owner's face edge runs from v1 to v0
  bool even = false;
  bool spoke = false;
};

// OpenSubdiv 3.5.0's Bfr reads uninitialised memory (and may crash) building the surface of a
// face whose neighbourhood overlaps itself around an interior valence-2 vertex when the mesh has
// sharp features (fixed after 3.5.0: PixarAnimationStudios/OpenSubdiv#1301; catmark_val2_interior
// triggers it). Those faces are evaluated instead through Far's own feature-adaptive patch table,
// built for them alone, with Bfr's defaults (sharp features isolated to level 6, smooth ones to
// 2, Gregory end caps), which agree with Bfr to rounding elsewhere. Their uvs are interpolated
// linearly over the (sub-)face, which is exact for the default face-varying option (linear
// everywhere) and an approximation for the others.
struct CatmullClarkMesh::FarFallback {
  struct Point {
    float p[3];
    void Clear(void* = nullptr) { p[0] = p[1] = p[2] = 0; }
    void AddWithWeight(const Point& s, float w) {
      p[0] += w * s.p[0];
      p[1] += w * s.p[1];
      p[2] += w * s.p[2];
    }
  };
  std::unique_ptr<Far::TopologyRefiner> refiner;
  std::unique_ptr<Far::PatchTable> table;
  std::unique_ptr<Far::PatchMap> map;
  std::unique_ptr<Far::PtexIndices> ptex;
  std::vector<Point> points;  // the cage, its refinement and the table's local points
};

struct CatmullClarkMesh::Factory {
  explicit Factory(const Far::TopologyRefiner& refiner, const Bfr::SurfaceFactory::Options& options)
      : factory(refiner, options) {}
  Bfr::RefinerSurfaceFactory<> factory;
};

// Quad corners in Bfr's parameterisation of a quad (counter-clockwise from (0,0)).
inline constexpr float kQuadCorner[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};

}  // namespace razor
