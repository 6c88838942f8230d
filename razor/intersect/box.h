// The ray-box slab test every walk shares (kD nodes, patch and grid boxes, lattice BVH nodes).
#pragma once

#include "razor/core/ray.h"
#include "razor/core/vecmath.h"

namespace razor {

// Slab test against a box; the far distance is grown by 1 + 2 gamma(3) so that rounding cannot
// reject a box the ray touches (pbrt-v4, 6.1.2).
inline bool intersectBox(const Bounds3f& b, const Ray& ray, const Vec3f& invDir, float tMax,
                         float* tEnter, float* tExit) {
  // All three slabs, then one comparison: no branch per axis (this runs for every node and
  // patch a ray meets). NaN (0 * inf, a ray in the slab's plane) must not shrink the interval:
  // each max/min below keeps its left operand when the comparison fails.
  float t0 = ray.tMin, t1 = tMax;
  for (int a = 0; a < 3; ++a) {
    const float tLower = (b.lower[a] - ray.origin[a]) * invDir[a];
    const float tUpper = (b.upper[a] - ray.origin[a]) * invDir[a];
    const float tNear = invDir[a] >= 0 ? tLower : tUpper;
    const float tFar = (invDir[a] >= 0 ? tUpper : tLower) * (1 + 2 * gamma(3));
    t0 = tNear > t0 ? tNear : t0;
    t1 = tFar < t1 ? tFar : t1;
  }
  *tEnter = t0;
  *tExit = t1;
  return t0 <= t1;
}

}  // namespace razor
