// Discrete levels of detail and the fine-to-coarse correspondence (paper 4.1).
//
// Level l of the scene is every base patch tessellated with the uniform world-space edge
// threshold E_l = E_0 / 2^l (E_0 about the scene's diagonal, so level 0 is the cage). Edge rates
// are powers of two chosen from the edge alone, so level l is crack free and watertight on its
// own, and halving the threshold doubles each rate or leaves it: every level's lattice nests in
// the next finer one. Each level-l vertex knows its corresponding point P_{l-1} on the level
// (l-1) surface: the piecewise-linear interpolation of the coarse lattice at the vertex's
// parameters, computed from the edge alone (canonical orientation) on patch boundaries so that
// neighbours get the same bits. A ray then intersects the per-vertex blend of the two (accel/
// multires_engine.h), which stays watertight because both levels are.
//
// The level system sees a patch through LevelPatch (rates for a threshold, a lattice vertex
// function, canonical edge orientation), so planar and Catmull-Clark patches both plug in.
#pragma once

#include <atomic>
#include <cmath>
#include <cstddef>
#include <functional>
#include <memory>
#include <vector>

#include "razor/geometry/catmull_clark.h"
#include "razor/geometry/planar.h"
#include "razor/geometry/scene_patches.h"
#include "razor/scene/scene.h"

namespace razor {

constexpr int kMaxLevels = 14;

// The discrete levels: level l has edge threshold E_0 / 2^l.
struct LevelSet {
  float e0 = 1;               // world-space edge threshold of level 0
  int count = kMaxLevels;     // 1..kMaxLevels
  float threshold(int level) const { return std::ldexp(e0, -level); }
};

// ---------------------------------------------------------------------------------------------
// What the level system asks of a patch kind

// One base patch instance, as the level system sees it. The contract (planar.h's, which the
// Catmull-Clark system shares):
//  * rates(E) gives power-of-two edge rates that depend on each edge alone (and E), interior
//    rates nu >= the rates of edges 0 and 2, nv >= those of edges 1 and 3, and halving E at most
//    doubles each rate;
//  * vertex(rates, i, j) evaluates lattice vertex (i, j), 0 <= i <= nu, 0 <= j <= nv, in the
//    patch's frame (world space relative to origin(), see below); a boundary vertex on edge e at index `along` lies at the edge's own lattice index
//    along * rates.edge[e] / n (n the interior rate along that edge), evaluated from the edge
//    alone in its canonical orientation, so both patches that share an edge compute the same
//    bits. The edge a lattice vertex belongs to is decided as planarVertex does: j == 0 edge 0,
//    j == nv edge 2, i == 0 edge 3, i == nu edge 1.
//
// Where a patch edge lies on its canonical curve (a cage edge, or for Catmull-Clark n-gon
// sub-faces half of one or a spoke), as CatmullClarkEdge says it: the curve's lattice at rate R
// has points K = 0..R; the patch edge at rate r (R, or R / 2 when `half`) has points k = 0..r in
// the direction of kEdgeCorners, and point k is curve point K = start * R / 2 + (reversed ? -k : k).
struct CanonicalEdge {
  bool reversed = false;
  bool half = false;
  uint8_t start = 0;  // in halves of the curve: 0, 1 or 2
};

//  * origin() is the patch's local origin, a world point: positions are world - origin. Every
//    patch of one mesh instance (scene node) has the SAME origin, so that the vertices they
//    share on their seams keep the same bits (watertightness across patches rests on it).
//
// Why a local origin: a float world coordinate at 1.5e5 has a spacing of 2^-6, coarser than the
// finest micropolygons of a shape of size 1 there, so world-space lattices collapse vertices and
// leak. Relative to an origin near the shape, the lattice keeps the precision the shape has in
// object space; rays are moved into the lattice's frame once per lattice test (MultiresEngine).
class LevelPatch {
 public:
  virtual ~LevelPatch() = default;
  // The world point lattice positions are relative to (0: world space).
  virtual Vec3f origin() const { return Vec3f(0.f); }
  virtual PatchRates rates(float edgeThreshold) const = 0;
  virtual void vertex(const PatchRates& rates, int i, int j, Vec3f* position, Vec3f* normal,
                      Vec2f* uv) const = 0;
  // Where edge e lies on its canonical curve.
  virtual CanonicalEdge canonicalEdge(int edge) const = 0;
  // Whether shading normals come from the lattice's own micro-geometry (displaced patches).
  virtual bool normalsFromLattice() const = 0;
  // Whether every level of the patch lies in one plane and covers the same region of it (an
  // undisplaced flat polygon): there no blend is needed inside the patch.
  virtual bool flat() const { return false; }
  virtual int material() const = 0;
};

// The frame's base patch instances, in a fixed order.
class PatchSource {
 public:
  virtual ~PatchSource() = default;
  virtual size_t size() const = 0;
  // World bounds that contain the patch at every level (and every blend of two levels).
  virtual Bounds3f bounds(size_t patch) const = 0;
  // Calls `use` with patch `patch`, made for the call only.
  virtual void visit(size_t patch, const std::function<void(const LevelPatch&)>& use) const = 0;
};

// The planar system's patches.
// `patch` is given in its frame (PlanarPatch::fromMesh with the frame's transform, see
// ScenePatchSource), `origin` the frame's world origin.
class PlanarLevelPatch final : public LevelPatch {
 public:
  explicit PlanarLevelPatch(const PlanarPatch& patch, Vec3f origin = Vec3f(0.f)) : patch_(patch), origin_(origin) {}
  Vec3f origin() const override { return origin_; }
  PatchRates rates(float edgeThreshold) const override;
  void vertex(const PatchRates& rates, int i, int j, Vec3f* position, Vec3f* normal,
              Vec2f* uv) const override {
    planarVertex(patch_, rates, i, j, position, normal, uv);
  }
  // A whole cage edge, oriented toward the larger mesh vertex id (as planar.cpp's edgePoint).
  CanonicalEdge canonicalEdge(int e) const override {
    const bool reversed = patch_.vertex[kEdgeCorners[e][0]] > patch_.vertex[kEdgeCorners[e][1]];
    return {reversed, false, uint8_t(reversed ? 2 : 0)};
  }
  bool normalsFromLattice() const override { return patch_.displacement != nullptr; }
  bool flat() const override;
  int material() const override { return patch_.material; }
  const PlanarPatch& patch() const { return patch_; }

 private:
  PlanarPatch patch_;
  Vec3f origin_;
};

// The Catmull-Clark system's patches (catmull_clark.h). `toWorld` maps object space into the
// patch's frame (the node's world transform less `origin`; see ScenePatchSource).
class CatmullClarkLevelPatch final : public LevelPatch {
 public:
  // `curveLengths`: the mesh instance's curve lengths under `toWorld`, kept for the frame as
  // catmullClarkRates fills them (ScenePatchSource owns them).
  CatmullClarkLevelPatch(const CatmullClarkMesh& mesh, int patch, const Transform& toWorld,
                         const Displacement* displacement, int material, Vec3f origin,
                         std::atomic<float>* curveLengths)
      : mesh_(mesh), patch_(patch), toWorld_(toWorld), displacement_(displacement), material_(material),
        origin_(origin), curveLengths_(curveLengths) {}
  Vec3f origin() const override { return origin_; }
  PatchRates rates(float edgeThreshold) const override;
  void vertex(const PatchRates& rates, int i, int j, Vec3f* position, Vec3f* normal,
              Vec2f* uv) const override {
    catmullClarkVertex(mesh_, patch_, toWorld_, rates, i, j, displacement_, position, normal, uv);
  }
  CanonicalEdge canonicalEdge(int e) const override {
    const CatmullClarkEdge& ce = mesh_.patchEdge(patch_, e);
    return {ce.reversed, ce.half, ce.start};
  }
  bool normalsFromLattice() const override { return displacement_ != nullptr; }
  int material() const override { return material_; }

 private:
  const CatmullClarkMesh& mesh_;
  int patch_;
  const Transform& toWorld_;
  const Displacement* displacement_;
  int material_;
  Vec3f origin_;
  std::atomic<float>* curveLengths_;
};

// A box given relative to `origin`, in world space: rounded outward, so that it holds every
// point (local + origin) of the local box exactly.
Bounds3f boundsInWorld(const Bounds3f& local, Vec3f origin);

// Every mesh instance of a scene, as every engine tessellates it: Catmull-Clark meshes through
// their surfaces (`surfaces[mesh]`, built by the caller and kept across frames), every other
// mesh (and every mesh when `surfaces` is empty) as planar patches. Reads the scene lazily: it
// must stay unchanged while the source is in use.
//
// Local origins (LevelPatch::origin): a node whose world bounds reach beyond `rebaseBeyond` (in
// any coordinate) gets its own origin, the world image of its mesh's object-bounds centre
// rounded to float, and its patches are evaluated through the frame transform: the world
// transform's linear part with translation (worldTranslation - origin) computed in double and
// rounded once, so local coordinates carry the rounding of the object-space magnitude, never
// of the world position. Nodes within `rebaseBeyond` keep world space (origin 0): there float
// world coordinates already resolve the finest micropolygons, and their bits (and images) stay
// as they were. MultiresEngine passes the magnitude at which the float spacing reaches 1/256 of
// its finest level's edge; the default keeps every node in world space.
class ScenePatchSource final : public PatchSource {
 public:
  ScenePatchSource(const Scene& scene, bool displacement,
                   std::vector<const CatmullClarkMesh*> surfaces = {}, float rebaseBeyond = kInfinity);
  size_t size() const override { return refs_.size(); }
  Bounds3f bounds(size_t patch) const override;
  void visit(size_t patch, const std::function<void(const LevelPatch&)>& use) const override;
  // Patch `patch` as a planar patch (a planar mesh's patches only), in its node's frame (corners
  // relative to origin(patch)).
  PlanarPatch planarPatch(size_t patch) const;
  // The local origin of patch `patch` (its node's; 0 where the node keeps world space).
  Vec3f origin(size_t patch) const { return frames_[refs_[patch].node].origin; }

 private:
  // Per scene node: its local origin and the transform from object space into that frame.
  struct Frame {
    Vec3f origin{0.f};
    Transform toFrame;
    // A Catmull-Clark node's curve lengths in this frame, each made once (catmullClarkRates).
    std::unique_ptr<std::atomic<float>[]> curveLengths;
  };
  const Displacement* displacementOf(const ScenePatch& r) const;
  const Scene& scene_;
  bool displacement_;
  std::vector<ScenePatch> refs_;  // scene_patches.h: the one enumeration every engine uses
  std::vector<Frame> frames_;
};

// ---------------------------------------------------------------------------------------------
// Correspondence

// A point of the coarse lattice as a weighted sum of up to three coarse lattice vertices,
// summed in this order: on a patch boundary the (one or two) vertices of the edge in its
// canonical orientation, so neighbours sum the same values in the same order.
struct CoarsePoint {
  int count = 1;
  int vertex[3] = {0, 0, 0};  // indices into the coarse lattice (row-major, nu + 1 per row)
  float weight[3] = {1, 0, 0};
  template <typename T>
  T evaluate(const T* lattice) const {
    if (count == 1) return lattice[vertex[0]];
    T sum = lattice[vertex[0]] * weight[0] + lattice[vertex[1]] * weight[1];
    if (count == 3) sum = sum + lattice[vertex[2]] * weight[2];
    return sum;
  }
};

// Where fine lattice vertex (i, j) at `fine` rates corresponds on the coarse lattice at
// `coarse` rates: the coarse cell's triangle (00,10,11) or (00,11,01) by the parametric
// diagonal, barycentric, in the interior (so each fine triangle lies in one coarse triangle and
// the fully coarse blend IS the coarse lattice: pairs of levels meet without a seam); on the
// boundary, the edge's coarse lattice segment at the vertex's (snapped) edge parameter, in the
// edge's canonical orientation. (makeLevelLattice keeps a flat patch's interior vertices as
// their own corresponding points.)
CoarsePoint correspondingPoint(const LevelPatch& patch, const PatchRates& fine,
                               const PatchRates& coarse, int i, int j);

// Which edge lattice vertex (i, j) lies on (-1: interior) and its index along that edge's own
// lattice (the snapped index), as planarVertex decides it.
int boundaryEdge(const PatchRates& rates, int i, int j, int* edgeIndex);

// ---------------------------------------------------------------------------------------------
// Lattices

// A node of a lattice's BVH over the cells [u0, u1) x [v0, v1). The left child follows its
// parent; `right` indexes the right child, or is -1 for a leaf (at most 2 x 2 cells). Boxes
// hold the cells' vertices and their corresponding points, so they hold every blend.
struct LatticeNode {
  Bounds3f box;
  uint16_t u0, v0, u1, v1;
  int32_t right;
};

// One patch at one level: (nu + 1) x (nv + 1) vertices, row-major, with the corresponding
// points on the next coarser level and a BVH. Its arrays live in a LatticeArena.
struct LevelLattice {
  PatchRates rates;        // this level's
  PatchRates coarseRates;  // level - 1's; equal to `rates` at level 0
  int level = 0;
  int material = 0;
  uint32_t nodeCount = 0;
  // Positions, coarse positions and BVH boxes are relative to this world point (the patch's
  // LevelPatch::origin; 0: world space). Rays are moved into this frame (origin - this) to be
  // tested; differences of positions (normals, shading derivatives) need no conversion.
  Vec3f origin{0.f};
  Vec3f* position = nullptr;        // relative to `origin`
  PackedNormal* normal = nullptr;   // unit shading normals (only hits read them: packed)
  Vec2f* uv = nullptr;
  // The corresponding points on level - 1 (at level 0: the vertices' own arrays).
  Vec3f* coarsePosition = nullptr;
  PackedNormal* coarseNormal = nullptr;
  Vec2f* coarseUv = nullptr;
  LatticeNode* nodes = nullptr;
  size_t bytes = 0;

  int row() const { return rates.nu + 1; }
  size_t vertexCount() const { return size_t(rates.nu + 1) * size_t(rates.nv + 1); }
  size_t cellCount() const { return size_t(rates.nu) * size_t(rates.nv); }
  const Bounds3f& bounds() const { return nodes[0].box; }  // in the lattice's frame
  Vec3f worldPosition(uint32_t v) const { return position[v] + origin; }
};

// Memory for one frame's lattices: a bump allocator (one per thread), freed all at once.
class LatticeArena {
 public:
  void* allocate(size_t bytes, size_t alignment = 16);
  void clear();
  size_t bytesAllocated() const { return allocated_; }

 private:
  static constexpr size_t kBlockBytes = size_t(1) << 20;
  std::vector<std::unique_ptr<std::byte[]>> blocks_;
  std::byte* next_ = nullptr;
  size_t left_ = 0;
  size_t allocated_ = 0;
};

// Rates equal edge for edge and inside.
inline bool operator==(const PatchRates& a, const PatchRates& b) {
  return a.edge == b.edge && a.nu == b.nu && a.nv == b.nv;
}

// Makes `patch` at `level` of `levels`: the lattice, the corresponding points on level - 1
// (evaluated from a scratch coarse lattice) and the BVH, all in `arena`.
LevelLattice* makeLevelLattice(const LevelPatch& patch, const LevelSet& levels, int level,
                               LatticeArena* arena);
// The same with the rates of the level and of the one below it (equal at level 0) given.
LevelLattice* makeLevelLattice(const LevelPatch& patch, const PatchRates& rates,
                               const PatchRates& coarseRates, int level, LatticeArena* arena);

// Recomputes the shading normals of a displaced lattice from its micro-geometry: central
// differences (one-sided at the border), oriented like the evaluated normals (as planar grids).
void latticeNormalsFromPositions(int nu, int nv, const Vec3f* position, Vec3f* normal);

}  // namespace razor
