#include "razor/geometry/grid.h"

namespace razor {

void GridHit::vertices(const Grid& g, uint32_t out[3]) const {
  const uint32_t row = g.nu + 1;
  const uint32_t v00 = cellV * row + cellU, v10 = v00 + 1, v01 = v00 + row, v11 = v01 + 1;
  if (triangle == 0) { out[0] = v00; out[1] = v10; out[2] = v11; }
  else { out[0] = v00; out[1] = v11; out[2] = v01; }
}

void GridStore::clear() {
  grids.clear();
  positions.clear();
  normals.clear();
  uvs.clear();
  bvh.clear();
  gridBvhs = true;
}

size_t GridStore::memoryBytes() const {
  return grids.capacity() * sizeof(Grid) + positions.capacity() * sizeof(Vec3f) +
         normals.capacity() * sizeof(Vec3f) + uvs.capacity() * sizeof(Vec2f) +
         bvh.capacity() * sizeof(GridBvhNode);
}

size_t GridStore::micropolygonCount() const {
  size_t n = 0;
  for (const Grid& g : grids) n += size_t(g.nu) * g.nv;
  return n;
}

// Leaves hold at most 2 x 2 cells (8 triangles): below that a box test costs about as much as
// the triangles it would skip.
static bool isBvhLeaf(int u0, int v0, int u1, int v1) { return u1 - u0 <= 2 && v1 - v0 <= 2; }

int GridStore::bvhNodeCount(int nu, int nv) {
  // Count by the same recursion as buildNode.
  struct Counter {
    static int count(int u0, int v0, int u1, int v1) {
      if (isBvhLeaf(u0, v0, u1, v1)) return 1;
      if (u1 - u0 >= v1 - v0) {
        int um = (u0 + u1) / 2;
        return 1 + count(u0, v0, um, v1) + count(um, v0, u1, v1);
      }
      int vm = (v0 + v1) / 2;
      return 1 + count(u0, v0, u1, vm) + count(u0, vm, u1, v1);
    }
  };
  return Counter::count(0, 0, nu, nv);
}

void GridStore::buildBvh(uint32_t g) {
  Grid& grid = grids[g];
  if (!gridBvhs) return;
  uint32_t next = grid.firstNode;
  buildNode(g, 0, 0, grid.nu, grid.nv, &next);
  grid.bounds = bvh[grid.firstNode].box;
}

int GridStore::buildNode(uint32_t g, int u0, int v0, int u1, int v1, uint32_t* next) {
  const Grid& grid = grids[g];
  const int index = int((*next)++);
  GridBvhNode node{};
  node.u0 = uint8_t(u0); node.v0 = uint8_t(v0); node.u1 = uint8_t(u1); node.v1 = uint8_t(v1);
  node.right = -1;
  if (isBvhLeaf(u0, v0, u1, v1)) {
    const uint32_t row = grid.nu + 1;
    for (int v = v0; v <= v1; ++v)
      for (int u = u0; u <= u1; ++u) node.box.extend(positions[grid.firstVertex + v * row + u]);
    node.box = node.box.conservative();
  } else if (u1 - u0 >= v1 - v0) {
    int um = (u0 + u1) / 2;
    int left = buildNode(g, u0, v0, um, v1, next);
    node.right = buildNode(g, um, v0, u1, v1, next);
    node.box = unite(bvh[left].box, bvh[node.right].box);
  } else {
    int vm = (v0 + v1) / 2;
    int left = buildNode(g, u0, v0, u1, vm, next);
    node.right = buildNode(g, u0, vm, u1, v1, next);
    node.box = unite(bvh[left].box, bvh[node.right].box);
  }
  bvh[index] = node;
  return index;
}

}  // namespace razor
