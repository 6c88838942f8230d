// The planar system (paper 4.1.2): each base patch is the control polygon of a bilinear patch,
// tessellated into grids at a power-of-two rate per parametric direction, and split in half
// along a direction while that rate exceeds the largest grid.
//
// No cracks, by construction: the rate of each patch edge is a function of that edge alone
// (its two end points and the edge-length target near it), so both patches that share an edge
// agree on it. A patch whose interior rate along an edge is higher than the edge's own rate
// moves its extra boundary vertices onto the edge's coarser lattice (degenerate triangles, no
// new geometry), and every boundary vertex is computed by one formula from the edge's end
// points alone, so neighbours share each boundary vertex bit for bit.
#pragma once

#include <array>
#include <functional>

#include "razor/geometry/grid.h"
#include "razor/scene/scene.h"

namespace razor {

constexpr int kMaxEdgeRate = 1024;

// One base patch, ready to tessellate: its cage corners in object space (p0 at (u,v) = (0,0),
// p1 at (1,0), p2 at (1,1), p3 at (0,1)), with the world transform of its node.
struct PlanarPatch {
  std::array<Vec3f, 4> p, n;
  std::array<Vec2f, 4> uv;
  std::array<int, 4> vertex;  // mesh vertex ids: orient shared edges the same way on both sides
  std::array<Vec3f, 4> world; // corners in world space
  const Transform* toWorld = nullptr;  // the node's world transform; must outlive the patch
  const Displacement* displacement = nullptr;  // null or Kind::None: flat
  int material = 0;

  static PlanarPatch fromMesh(const Mesh& mesh, const QuadPatch& quad, const Transform& toWorld,
                              const Material& material);
  Bounds3f worldBounds() const;  // conservative, including the displacement amplitude
  Vec3f faceNormal() const;                   // unit, object space
  Vec3f surfaceNormal(float u, float v) const;  // unit normal of the bilinear surface, object space
};

// Edge e runs from corner kEdgeCorners[e][0] to kEdgeCorners[e][1]: the bottom (v = 0), right
// (u = 1), top (v = 1) and left (u = 0) edges, each in the direction of increasing u or v.
constexpr int kEdgeCorners[4][2] = {{0, 1}, {1, 2}, {3, 2}, {0, 3}};

struct PatchRates {
  std::array<int, 4> edge;  // power-of-two tessellation rate of each edge
  int nu = 1, nv = 1;       // interior rates: max of the two opposite edges
  int gridsU() const { return std::max(1, nu / kMaxGridCells); }
  int gridsV() const { return std::max(1, nv / kMaxGridCells); }
  int gridCount() const { return gridsU() * gridsV(); }
};

// The world-space edge-length target at a point: the edge that should be tessellated there.
using EdgeTarget = std::function<float(const Bounds3f& worldRegion)>;

int edgeRate(Vec3f a, Vec3f b, float targetEdge);
PatchRates planarRates(const PlanarPatch& patch, const EdgeTarget& target);

// Lays out `store` for patches tessellated at `rates` (a prefix sum: each patch's grids in a row,
// each grid's vertices and BVH nodes in a row), replacing what it held: fills the grids' offsets,
// sizes and base patch, and sizes the vertex, normal, uv and BVH arrays for the tessellators to
// fill in parallel. Returns each patch's first grid (rates.size() + 1 entries). Without
// `gridBvhs` no BVH nodes are laid out and the tessellators build none (the Embree tracer: Embree
// builds its own hierarchy over the micropolygons).
std::vector<uint32_t> layoutGrids(const std::vector<PatchRates>& rates, GridStore* store, bool gridBvhs = true);

// What layoutGrids lays out for `rates`, counted before anything is allocated.
struct GridLayoutSize {
  uint64_t grids = 0, vertices = 0, cells = 0, bvhNodes = 0;
};
GridLayoutSize gridLayoutSize(const std::vector<PatchRates>& rates);

// A rectangle of the patch's vertex lattice: the sub-patch that one grid covers, found by
// halving the patch along u or v until it fits a grid.
struct SubPatch {
  int i0, j0, cellsU, cellsV;
};
SubPatch subPatchOfGrid(const PatchRates& rates, int gridIndex);

// Evaluates lattice vertex (i, j) of the patch at `rates`: world position, unit normal and
// texture coordinates.
void planarVertex(const PlanarPatch& patch, const PatchRates& rates, int i, int j, Vec3f* position,
                  Vec3f* normal, Vec2f* uv);

// Fills grid g of the store (whose vertex range is already allocated) and builds its BVH.
void tessellatePlanarGrid(const PlanarPatch& patch, const PatchRates& rates, const SubPatch& sub,
                          GridStore* store, uint32_t g);

// The displacement height of a procedural displacement at an object-space point.
float displacementHeight(const Displacement& d, Vec3f objectPoint, Vec2f uv);

}  // namespace razor
