// The geomorph intersection (intersect/geomorph.h) for W rays at once: one lattice's BVH walked
// by the lanes that reach it, each lane's vertices customised with its own weights (a geomorphed
// triangle differs from ray to ray) and W triangle tests per instruction. Lane for lane the
// scalar kernel's bits; only the order in which the packet visits nodes follows the majority of
// its lanes, which matters only for two triangles at exactly the same distance.
#pragma once

#include <bit>

#include "razor/core/lanes.h"
#include "razor/core/traversal_counts.h"
#include "razor/geometry/levels.h"
#include "razor/geometry/lod.h"
#include "razor/intersect/box.h"
#include "razor/intersect/triangle_packet.h"

namespace razor {

// The lanes' rays as the kernel reads them: origins in world space, directions, their
// reciprocals, shears and levels of detail.
template <int W>
struct LatticeLanes {
  using F = typename Lanes<W>::F;
  const F* origin;     // [3]
  const F* direction;  // [3]
  const F* inverse;    // [3]
  WatertightRays<W>* shear;  // its origins are set to the lanes' in the lattice's frame
  const RayLodLanes<W>* lod;
};

// The crossings of one micro-triangle, lanes `lanes`: cell, half, t and barycentrics per lane,
// the triangle as each lane intersected it and its vertices' weights.
template <int W>
struct LatticeLaneCrossings {
  using F = typename Lanes<W>::F;
  typename Lanes<W>::Mask lanes;
  int cellU, cellV, triangle;
  F t, b0, b1, b2;
  const F* vertex[3];  // each [3]
  const F* weight[3];
};

// The lanes `m` against the subtree at `start` of the lattice's BVH, each within its window
// [lo, hi]; blended with the coarser level where `blend` (weights from the lanes' RayLod).
// kAnyHit: lanes that hit join `blocked` and leave the walk; otherwise each lane narrows to its
// closest hit. `onCrossings(const LatticeLaneCrossings<W>&)` receives every triangle's hits.
// `blocked` lanes are skipped. kCount: adds the BVH nodes it visits, the triangles it tests and
// the vertices it blends to `counts`, each step with the lanes active there.
template <int W, bool kAnyHit, bool kCount = false, typename OnCrossings>
[[gnu::always_inline]] inline void intersectGeomorphLatticePacket(const LevelLattice& lattice, uint32_t start,
                                                                  const LatticeLanes<W>& rays, bool blend,
                                                                  float invCoarseScale2, typename Lanes<W>::F lo,
                                                                  typename Lanes<W>::F hi, typename Lanes<W>::Mask m,
                                                                  typename Lanes<W>::Mask* blocked,
                                                                  OnCrossings&& onCrossings,
                                                                  TraversalCountsIf<kCount> counts = {}) {
  using L = Lanes<W>;
  using F = typename L::F;
  using Mask = typename L::Mask;
  const int row = lattice.row();
  F closest = hi;  // per lane: the window's end, then the closest hit in it
  // The lanes in the lattice's frame: boxes, projections, triangles.
  F o[3];
  for (int a = 0; a < 3; ++a) o[a] = rays.origin[a] - lattice.origin[a];
  WatertightRays<W>& wray = *rays.shear;
  for (int a = 0; a < 3; ++a) wray.origin[a] = o[a];
  F enter, exit;
  m = boxLanes<W>(lattice.nodes[start].box, o, rays.inverse, lo, closest, m, &enter, &exit);
  if (!m) return;
  struct Entry {
    int node;
    Mask mask;
    F tEnter;
  };
  Entry stack[64];
  int top = 0;
  stack[top++] = {int(start), m, enter};
  while (top > 0) {
    const Entry entry = stack[--top];
    Mask active = entry.mask & ~*blocked & ~L::mask(entry.tEnter > closest);
    if (!active) continue;
    if constexpr (kCount) counts->latticeNodes.add(uint64_t(std::popcount(active)));
    const LatticeNode& node = lattice.nodes[entry.node];
    if (node.right >= 0) {
      const int left = entry.node + 1, right = node.right;
      F l0, l1, r0, r1;
      const Mask hitLeft = boxLanes<W>(lattice.nodes[left].box, o, rays.inverse, lo, closest, active, &l0, &l1);
      const Mask hitRight = boxLanes<W>(lattice.nodes[right].box, o, rays.inverse, lo, closest, active, &r0, &r1);
      // The child nearer for most lanes is walked first (the scalar rule for one lane).
      const Mask both = hitLeft & hitRight;
      const bool leftFirst = 2 * std::popcount(both & L::mask(l0 <= r0)) >= std::popcount(both);
      if (leftFirst) {
        if (hitRight) stack[top++] = {right, hitRight, r0};
        if (hitLeft) stack[top++] = {left, hitLeft, l0};
      } else {
        if (hitLeft) stack[top++] = {left, hitLeft, l0};
        if (hitRight) stack[top++] = {right, hitRight, r0};
      }
      continue;
    }
    // The leaf's vertices (at most 3 x 3), customised per lane.
    F v[9][3], w[9];
    const int du = node.u1 - node.u0 + 1;
    for (int j = node.v0; j <= node.v1; ++j)
      for (int i = node.u0; i <= node.u1; ++i) {
        const int src = j * row + i, dst = (j - node.v0) * du + (i - node.u0);
        const Vec3f fine = lattice.position[src];
        w[dst] = L::splat(1.f);
        for (int a = 0; a < 3; ++a) v[dst][a] = L::splat(fine[a]);
        if (!blend) continue;
        if constexpr (kCount) counts->blends.add(uint64_t(std::popcount(active)));
        w[dst] = rays.lod->weight(rays.lod->project(fine, o, rays.direction), invCoarseScale2);
        const Vec3f coarse = lattice.coarsePosition[src];
        if (fine == coarse) continue;  // blendVertex: v itself
        for (int a = 0; a < 3; ++a) {
          const F mixed = coarse[a] + (fine[a] - coarse[a]) * w[dst];
          v[dst][a] = L::select(w[dst] >= 1.f, v[dst][a], L::select(w[dst] <= 0.f, L::splat(coarse[a]), mixed));
        }
      }
    // Each vertex in each lane's ray space once (four triangles of a 2 x 2 leaf share one).
    ShearedVertex<W> sheared[9];
    for (int k = 0; k < (node.v1 - node.v0 + 1) * du; ++k) sheared[k] = shear(wray, v[k]);
    for (int cv = node.v0; cv < node.v1 && active; ++cv)
      for (int cu = node.u0; cu < node.u1 && active; ++cu) {
        const int i00 = (cv - node.v0) * du + (cu - node.u0);
        const int corner[2][3] = {{i00, i00 + 1, i00 + du + 1}, {i00, i00 + du + 1, i00 + du}};
        for (int tri = 0; tri < 2 && active; ++tri) {
          const int* c = corner[tri];
          LatticeLaneCrossings<W> x;
          x.t = F{}, x.b0 = F{}, x.b1 = F{}, x.b2 = F{};
          if constexpr (kCount) counts->triangles.add(uint64_t(std::popcount(active)));
          x.lanes = intersectTriangles<W>(wray, v[c[0]], v[c[1]], v[c[2]], sheared[c[0]], sheared[c[1]], sheared[c[2]], lo,
                                          closest, active, &x.t, &x.b0, &x.b1, &x.b2);
          if (!x.lanes) continue;
          x.cellU = cu, x.cellV = cv, x.triangle = tri;
          for (int a = 0; a < 3; ++a) x.vertex[a] = v[c[a]], x.weight[a] = &w[c[a]];
          onCrossings(x);
          if (kAnyHit) {
            *blocked |= x.lanes;
            active &= ~x.lanes;
            continue;
          }
          closest = L::select(L::fromMask(x.lanes), x.t, closest);
        }
      }
  }
}

}  // namespace razor
