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

// Visits the grid's BVH front to back; `onLeafCell` tests one cell and returns true to stop.
template <typename CellTest>
static bool traverseGridBvh(const GridStore& store, const Grid& grid, const Ray& ray,
                            const Vec3f& invDir, const float* tMax, CellTest&& onLeafCell) {
  int stack[32];
  int top = 0;
  stack[top++] = int(grid.firstNode);
  bool any = false;
  while (top > 0) {
    const GridBvhNode& node = store.bvh[stack[--top]];
    float t0, t1;
    if (!intersectBox(node.box, ray, invDir, *tMax, &t0, &t1)) continue;
    if (node.right < 0) {
      for (int v = node.v0; v < node.v1; ++v)
        for (int u = node.u0; u < node.u1; ++u)
          if (onLeafCell(u, v)) { any = true; }
      continue;
    }
    const int left = int(&node - store.bvh.data()) + 1;
    // Visit the nearer child first: push the farther one below it.
    const GridBvhNode& l = store.bvh[left];
    const GridBvhNode& r = store.bvh[node.right];
    int axis = maxDimension(abs(r.box.center() - l.box.center()));
    bool leftFirst = (r.box.center()[axis] - l.box.center()[axis]) * ray.direction[axis] >= 0;
    if (leftFirst) { stack[top++] = node.right; stack[top++] = left; }
    else { stack[top++] = left; stack[top++] = node.right; }
  }
  return any;
}

bool GridStore::intersect(uint32_t g, const Ray& ray, const WatertightRay& wray,
                          const Vec3f& invDir, GridHit* hit) const {
  const Grid& grid = grids[g];
  const Vec3f* p = &positions[grid.firstVertex];
  const uint32_t row = grid.nu + 1;
  return traverseGridBvh(*this, grid, ray, invDir, &hit->t, [&](int u, int v) {
    const uint32_t i00 = v * row + u;
    const Vec3f p00 = p[i00], p10 = p[i00 + 1], p01 = p[i00 + row], p11 = p[i00 + row + 1];
    TriangleHit th;
    bool found = false;
    if (intersectTriangle(wray, p00, p10, p11, ray.tMin, hit->t, &th)) {
      *hit = {th.t, th.b0, th.b1, th.b2, g, uint16_t(u), uint16_t(v), 0};
      found = true;
    }
    if (intersectTriangle(wray, p00, p11, p01, ray.tMin, hit->t, &th)) {
      *hit = {th.t, th.b0, th.b1, th.b2, g, uint16_t(u), uint16_t(v), 1};
      found = true;
    }
    return found;
  });
}

bool GridStore::occluded(uint32_t g, const Ray& ray, const WatertightRay& wray,
                         const Vec3f& invDir) const {
  const Grid& grid = grids[g];
  const Vec3f* p = &positions[grid.firstVertex];
  const uint32_t row = grid.nu + 1;
  float tMax = ray.tMax;
  bool hitAny = false;
  traverseGridBvh(*this, grid, ray, invDir, &tMax, [&](int u, int v) {
    if (hitAny) return false;
    const uint32_t i00 = v * row + u;
    const Vec3f p00 = p[i00], p10 = p[i00 + 1], p01 = p[i00 + row], p11 = p[i00 + row + 1];
    TriangleHit th;
    if (intersectTriangle(wray, p00, p10, p11, ray.tMin, ray.tMax, &th) ||
        intersectTriangle(wray, p00, p11, p01, ray.tMin, ray.tMax, &th)) {
      hitAny = true;
      tMax = -kInfinity;  // stops the traversal: no box passes tMax < tMin
    }
    return hitAny;
  });
  return hitAny;
}

}  // namespace razor
