// Grids (paper 4.2.3): small regular meshes of (nu+1) x (nv+1) vertices made by tessellating a
// patch, each with a little bounding volume hierarchy built from its own lattice structure.
// Every cell is two triangles, (00, 10, 11) and (00, 11, 01), tested watertight.
#pragma once

#include <cstdint>
#include <vector>

#include "razor/core/ray.h"

namespace razor {

// The largest grid side in cells; bigger patches are split before they are tessellated.
constexpr int kMaxGridCells = 8;

// A node of a grid's BVH over a rectangle of cells [u0, u1) x [v0, v1). The left child follows
// its parent; `right` indexes the right child, or is -1 for a leaf.
struct GridBvhNode {
  Bounds3f box;
  uint8_t u0, v0, u1, v1;
  int32_t right;
};

struct Grid {
  uint32_t firstVertex = 0;  // into GridStore's vertex arrays, row-major, (nu+1) per row
  uint32_t firstNode = 0;    // into GridStore::bvh
  uint16_t nu = 0, nv = 0;   // cells per direction
  int32_t material = 0;
  uint32_t basePatch = 0;    // the frame's base patch index it came from
  Bounds3f bounds;
  uint32_t vertexCount() const { return uint32_t(nu + 1) * (nv + 1); }
};

// Where a ray met a grid.
struct GridHit {
  float t = kInfinity;
  float b0 = 0, b1 = 0, b2 = 0;  // barycentric weights of the triangle's vertices
  uint32_t grid = ~0u;
  uint16_t cellU = 0, cellV = 0;
  uint8_t triangle = 0;  // 0: (00,10,11); 1: (00,11,01)
  bool valid() const { return grid != ~0u; }
  // The three vertex indices (relative to the grid's first vertex) of the hit triangle.
  void vertices(const Grid& g, uint32_t out[3]) const;
};

// All grids of a frame with their vertices: one allocation per array, not one per grid.
class GridStore {
 public:
  std::vector<Grid> grids;
  std::vector<Vec3f> positions;  // world space
  std::vector<Vec3f> normals;    // world space shading normals, unit length
  std::vector<Vec2f> uvs;        // texture coordinates
  std::vector<GridBvhNode> bvh;
  bool gridBvhs = true;  // whether grids get BVHs (layoutGrids)

  void clear();
  size_t memoryBytes() const;
  size_t micropolygonCount() const;  // cells (quads) over all grids

  // Builds grid g's BVH from its vertices (appends to `bvh`, sets firstNode and bounds); nothing
  // where the store keeps no grid BVHs (its grids' bounds stay empty).
  void buildBvh(uint32_t g);
  static int bvhNodeCount(int nu, int nv);

  // Rays against a grid: intersect/grid_intersect.h.

 private:
  int buildNode(uint32_t g, int u0, int v0, int u1, int v1, uint32_t* next);
};

}  // namespace razor
