// The ray-box slab test every walk shares (kD nodes, patch, grid and leaf boxes, lattice BVH
// nodes), for one ray and for W lanes.
#pragma once

#include "razor/core/lanes.h"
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

// intersectBox for every lane in `m` within [t0, t1], the box and the lanes'
// origins `o` in one frame, `inverse` their reciprocal directions: the lanes that meet the box,
// with their entry and exit distances.
template <int W>
[[gnu::always_inline]] inline typename Lanes<W>::Mask boxLanes(const Bounds3f& b, const typename Lanes<W>::F* o,
                                                               const typename Lanes<W>::F* inverse, typename Lanes<W>::F t0,
                                                               typename Lanes<W>::F t1, typename Lanes<W>::Mask m,
                                                               typename Lanes<W>::F* enter, typename Lanes<W>::F* exit) {
  using L = Lanes<W>;
  using F = typename L::F;
  using I = typename L::I;
  for (int a = 0; a < 3; ++a) {
    const F origin = o[a], inv = inverse[a];
    const F tLower = (b.lower[a] - origin) * inv;
    const F tUpper = (b.upper[a] - origin) * inv;
    const I positive = inv >= 0.f;
    const F tNear = L::select(positive, tLower, tUpper);
    const F tFar = L::select(positive, tUpper, tLower) * (1 + 2 * gamma(3));
    t0 = L::select(tNear > t0, tNear, t0);
    t1 = L::select(tFar < t1, tFar, t1);
  }
  *enter = t0;
  *exit = t1;
  return m & L::mask(t0 <= t1);
}

}  // namespace razor
