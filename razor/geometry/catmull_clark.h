// The Catmull-Clark system (paper 4.1.2; built in catmull_clark.cpp, evaluated in
// catmull_clark_evaluate.cpp, tessellated in catmull_clark_tessellate.cpp, their shared records in
// catmull_clark_data.h): each mesh is a Catmull-Clark subdivision surface,
// evaluated on its limit through OpenSubdiv's Bfr (one Bfr::Surface per face: a bicubic
// B-spline patch where the mesh is regular, OpenSubdiv's adaptive refinement with end caps
// where it is not), and tessellated into grids at a power-of-two rate per parametric direction.
//
// Base patches: a quad face is one patch over the unit square; a triangle or n-gon is split
// into n quad sub-faces (Bfr's quad sub-face parameterisation, as Ptex numbers them): sub-face
// k has (0,0) at face vertex k, (1,0) at the midpoint of face edge k, (0,1) at the midpoint of
// face edge k-1 and (1,1) at the face centre. Holes and faces without a limit surface (boundary
// interpolation "none") have no patches.
//
// No cracks, by construction (as in planar.h): patch edges lie on canonical curves, the cage
// edges and the "spokes" of n-gons (edge midpoint to face centre). Each curve has one rate, a
// power of two computed from that curve alone; a patch edge that covers half of a cage edge
// (an n-gon sub-face) runs at half that rate, so such cage edges have rate >= 2. A patch's
// interior rate along u (v) is the larger of its two u (v) edge rates; its boundary vertices
// are snapped onto the edge's coarser lattice (degenerate triangles, no new geometry) and are
// evaluated by the curve's canonical owner (one face, one Bfr parameter, one code path, the
// displacement included), so every patch that meets a curve, vertex, edge midpoint or face
// centre produces the same bits there.
//
// Evaluation: a regular face (one bicubic) goes through 16 Bezier points made from Bfr's own
// evaluation at 4 x 4 parameters each time the cage moves (exact for a bicubic; several times
// faster than Bfr per point, and rows of a grid share their v work); other faces through their
// Bfr surface. Faces that OpenSubdiv 3.5.0's Bfr mis-builds (next to an interior valence-2 vertex
// when the mesh has sharp features) go through Far's patch table instead (usesFarFallback).
//
// Tags follow OpenSubdiv's OBJ shapes (regression/common/far_utils.h): interpolateboundary 0 is
// none, 1 edge and corner, 2 edge only (edge only when absent); facevaryinginterpolateboundary
// 0..5 (linear none, corners only, +1, +2, boundaries, all; all when absent); creasemethod
// normal | chaikin; smoothtriangles catmark | smooth; crease, corner, hole. Others are ignored.
//
// Threads: a CatmullClarkMesh is built once per Mesh (its topology persists across frames);
// setPositions() recomputes the patch points from the frame's cage (itself parallel; not to be
// called while other threads evaluate); everything else is const and may run on many threads at
// once (no shared scratch, no allocation per vertex).
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include <opensubdiv/version.h>

#include "razor/geometry/planar.h"
#include "razor/scene/scene.h"

namespace OpenSubdiv {
namespace OPENSUBDIV_VERSION {
namespace Far {
class TopologyRefiner;
}
}  // namespace OPENSUBDIV_VERSION
}  // namespace OpenSubdiv

namespace razor {

// Where a patch edge lies on its canonical curve. The curve's lattice at rate R has points
// K = 0..R (K / R along the curve, from its start). The patch edge at rate r (= R, or R / 2 when
// `half`) has points k = 0..r in the direction of kEdgeCorners; point k is curve point
// K = start * R / 2 + (reversed ? -k : k).
struct CatmullClarkEdge {
  int curve = -1;       // [0, cageEdgeCount): a cage edge (Far's level-0 edge index); above: a spoke
  bool half = false;    // covers half of the curve (an n-gon sub-face along a cage edge)
  bool reversed = false;
  uint8_t start = 0;    // where the patch edge's point 0 lies on the curve, in halves (0, 1 or 2)
};

// The face (and its local edge) whose Bfr surface evaluates a curve's interior points.
struct CatmullClarkOwner {
  int face = -1;
  int localEdge = -1;  // for a cage edge: the edge's index within the face; for a spoke: its index
};

struct CatmullClarkPatchInfo {
  int face = -1;
  int subFace = -1;  // -1 for a quad face, else k of the n-gon's sub-faces
  CatmullClarkEdge edge[4];
};

class CatmullClarkMesh {
 public:
  // Builds the topology (creases, corners, holes, boundary options from the mesh's tags) and one
  // Bfr surface per face, and evaluates the cage in `mesh.positions`. Throws razor::Error naming
  // the mesh on bad topology or tags.
  explicit CatmullClarkMesh(const Mesh& mesh);
  ~CatmullClarkMesh();
  CatmullClarkMesh(const CatmullClarkMesh&) = delete;
  CatmullClarkMesh& operator=(const CatmullClarkMesh&) = delete;

  const std::string& name() const { return name_; }
  int patchCount() const { return int(patches_.size()); }
  int faceCount() const;
  int cageEdgeCount() const { return cageEdgeCount_; }
  int curveCount() const;
  bool hasUvs() const { return hasUvs_; }
  const CatmullClarkPatchInfo& patch(int p) const { return patches_[p]; }
  int firstPatchOfFace(int face) const;  // -1: the face has no limit surface
  // The face's Bfr surface is a single regular bicubic patch (no irregular feature).
  bool isRegularFace(int face) const;
  // The face is evaluated through Far's patch table instead of Bfr (an OpenSubdiv 3.5.0 Bfr bug
  // around interior valence-2 vertices with sharp features; see the .cpp).
  bool usesFarFallback(int face) const;
  const OpenSubdiv::Far::TopologyRefiner& refiner() const { return *refiner_; }

  // Per frame: the cage's object-space positions (as many as the mesh has vertices).
  void setPositions(const std::vector<Vec3f>& positions);

  // Object-space limit position, unit normal (a safe fallback at degenerate points) and uv
  // (face-varying if the mesh has uvs, else the patch parameter) at (u, v) of patch p. Any of
  // the outputs may be null.
  void evaluate(int patch, float u, float v, Vec3f* P, Vec3f* N, Vec2f* uv) const;
  // A row of points (u[k], v), k < count, of patch p: the same results, bit for bit, as
  // evaluate() point by point, with the work along v shared where the face is regular.
  void evaluateRow(int patch, float v, int count, const float* u, Vec3f* P, Vec3f* N, Vec2f* uv) const;
  // The same, at the Bfr parameter of a face (the unit square of a quad; tiles of an n-gon).
  void evaluateFace(int face, const float st[2], Vec3f* P, Vec3f* N, Vec2f* uv) const;
  // Point K of curve c at rate R (K in 0..R), evaluated canonically: every patch that needs this
  // point gets these bits. uv is the owner's (displacement textures read it; at a uv seam the
  // patch's own uv differs).
  // `face` (if not null) receives the face whose surface evaluated it.
  void curvePoint(int curve, int K, int R, Vec3f* P, Vec3f* N, Vec2f* uv, int* face = nullptr) const;

  // A conservative object-space bound of patch p's limit surface: the hull of its face's patch
  // points (Bfr's evaluation is a convex combination of them), padded for rounding.
  Bounds3f patchBounds(int patch) const;
  // The same hull transformed point by point: tighter than transforming the object box.
  Bounds3f patchBounds(int patch, const Transform& toWorld) const;

  const CatmullClarkEdge& patchEdge(int patch, int e) const { return patches_[patch].edge[e]; }
  CatmullClarkOwner curveOwner(int curve) const;
  // Cage edges next to a triangle or n-gon need an even rate (its sub-faces take half each).
  bool curveNeedsEvenRate(int curve) const;

 private:
  struct FaceData;
  struct CurveData;
  struct VertexOwner {
    int face = -1, corner = -1;
  };
  void buildCurves();
  void facePoint(int face, const float st[2], Vec3f* P, Vec3f* N, Vec2f* uv) const;
  void farPoint(int face, const float st[2], Vec3f* P, Vec3f* N, Vec2f* uv) const;
  void faceDerivatives(int face, const float st[2], Vec3f* P, Vec3f* du, Vec3f* dv) const;
  Vec3f faceNormal(int face, const float st[2], Vec3f du, Vec3f dv) const;
  void faceUv(int face, const float st[2], Vec2f* uv) const;
  int cageEdgePoint(int edge, float t, Vec3f* P, Vec3f* N, Vec2f* uv) const;  // returns the face
  int vertexPoint(int vertex, Vec3f* P, Vec3f* N, Vec2f* uv) const;

  std::string name_;
  bool hasUvs_ = false;
  int vertexCount_ = 0;
  int cageEdgeCount_ = 0;
  std::unique_ptr<OpenSubdiv::Far::TopologyRefiner> refiner_;
  struct Factory;
  std::unique_ptr<Factory> factory_;
  struct FarFallback;
  std::unique_ptr<FarFallback> fallback_;
  std::vector<Vec2f> uvs_;            // for the fallback's uvs
  std::vector<int> faceUvIndices_, faceStart_;
  std::vector<FaceData> faces_;
  std::vector<CatmullClarkPatchInfo> patches_;
  std::vector<CurveData> curves_;
  std::vector<VertexOwner> vertexOwners_;
  std::vector<float> patchPoints_;    // per face, xyz, from the current positions
  std::vector<float> uvPatchPoints_;  // per face, uv (static)
  std::vector<Bounds3f> faceBounds_;  // object space, from the current positions
  std::vector<Vec3f> bezier_;         // regular faces: 16 bicubic Bezier points, from the positions

  template <typename Visit>
  void forEachHullPoint(int face, Visit&& visit) const;  // points whose hull holds the face's surface
  Bounds3f hullBounds(int face, const Transform& toSpace) const;
};

// Curve c's world-space length (chords through 5 canonical points) and, where `region` is given,
// the box of those points.
float catmullClarkCurveLength(const CatmullClarkMesh& mesh, int curve, const Transform& toWorld,
                              Bounds3f* region = nullptr);
// The rate of curve c: a power of two in [1, kMaxEdgeRate] (even where the curve needs it), from
// its world-space length and the target in its region.
int catmullClarkCurveRate(const CatmullClarkMesh& mesh, int curve, const Transform& toWorld,
                          const EdgeTarget& target);
// All curve rates of a mesh instance (each curve once, instead of once per adjacent patch; in
// parallel, so `target` must be safe to call from several threads).
std::vector<int> catmullClarkCurveRates(const CatmullClarkMesh& mesh, const Transform& toWorld,
                                        const EdgeTarget& target);
// Patch rates from the curve rates: each edge at its curve's rate (half for half edges),
// interior rates the larger of opposite edges.
PatchRates catmullClarkRates(const CatmullClarkMesh& mesh, int patch, const std::vector<int>& curveRates);
PatchRates catmullClarkRates(const CatmullClarkMesh& mesh, int patch, const Transform& toWorld,
                             const EdgeTarget& target);
// The same for one edge length everywhere (the levels' thresholds), from the curves' lengths
// kept in `lengths` (one per curve of the mesh instance, NaN until first needed; filled here, by
// any thread: every thread computes the same length). A patch's rates at every level then cost
// its four lengths once per frame instead of 20 limit evaluations per level.
PatchRates catmullClarkRates(const CatmullClarkMesh& mesh, int patch, const Transform& toWorld, float edgeThreshold,
                             std::atomic<float>* lengths);

// Conservative world-space bound of a patch, padded by the displacement amplitude.
Bounds3f catmullClarkWorldBounds(const CatmullClarkMesh& mesh, int patch, const Transform& toWorld,
                                 const Displacement* displacement);

// Lattice vertex (i, j) of patch p at `rates`: world position, unit world normal and uv. On
// the patch border the vertex is snapped to the edge's lattice and evaluated canonically.
void catmullClarkVertex(const CatmullClarkMesh& mesh, int patch, const Transform& toWorld,
                        const PatchRates& rates, int i, int j, const Displacement* displacement,
                        Vec3f* position, Vec3f* normal, Vec2f* uv);

// Fills grid g of the store (its vertex and BVH ranges already allocated, nu/nv set to the
// sub-patch's cells) and builds its BVH. `displacement` null or Kind::None: no displacement.
void tessellateCatmullClarkGrid(const CatmullClarkMesh& mesh, int patch, const Transform& toWorld,
                                const PatchRates& rates, const SubPatch& sub, GridStore* store,
                                uint32_t g, const Displacement* displacement);

}  // namespace razor
