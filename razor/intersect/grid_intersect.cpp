#include "razor/intersect/grid_intersect.h"

#include "razor/intersect/box.h"

namespace razor {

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

bool intersectGrid(const GridStore& store, uint32_t g, const Ray& ray, const WatertightRay& wray, const Vec3f& invDir,
                   GridHit* hit) {
  const Grid& grid = store.grids[g];
  const Vec3f* p = &store.positions[grid.firstVertex];
  const uint32_t row = grid.nu + 1;
  return traverseGridBvh(store, grid, ray, invDir, &hit->t, [&](int u, int v) {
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

bool occludedGrid(const GridStore& store, uint32_t g, const Ray& ray, const WatertightRay& wray, const Vec3f& invDir) {
  const Grid& grid = store.grids[g];
  const Vec3f* p = &store.positions[grid.firstVertex];
  const uint32_t row = grid.nu + 1;
  float tMax = ray.tMax;
  bool hitAny = false;
  traverseGridBvh(store, grid, ray, invDir, &tMax, [&](int u, int v) {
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
