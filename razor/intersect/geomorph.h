// The geomorph intersection (paper 4.1.3): one ray against one level lattice of a patch, each
// level-f vertex V customised for this ray to P + w (V - P), P its point on level f - 1 and w the
// ray's weight at V's projection onto it (RayLod::weight). The weights belong to vertices, so
// the triangles that share V move it to the same bits and the blended surface stays watertight.
// The lattice's BVH is walked front to back; each leaf's (at most 3 x 3) customised vertices are
// made once. The packet twin is intersect/geomorph_packet.h.
#pragma once

#include "razor/core/traversal_counts.h"
#include "razor/geometry/grid.h"
#include "razor/geometry/levels.h"
#include "razor/geometry/lod.h"
#include "razor/intersect/box.h"
#include "razor/intersect/triangle.h"

namespace razor {

// The customised vertex: P + w (V - P). Exactly V at w = 1 and exactly P at w = 0, and a pure
// function of (V, P, w), so every triangle that shares V moves it to the same bits.
inline Vec3f blendVertex(Vec3f v, Vec3f p, float w) {
  if (w >= 1 || v == p) return v;
  if (w <= 0) return p;
  return p + (v - p) * w;
}

// How a ray sees one lattice: blended with the coarser level (the pair's weights from `lod`,
// given the inverse square of the coarse level's scale) or as its own vertices.
struct LatticeBlend {
  const RayLod* lod = nullptr;
  float invCoarseScale2 = 0;
  bool on = false;
};

// One micro-triangle a ray crossed: its cell and half (0: (00,10,11); 1: (00,11,01)), the hit,
// the triangle as intersected (in the lattice's frame) and its vertices' weights.
struct LatticeCrossing {
  int cellU, cellV, triangle;
  TriangleHit hit;
  Vec3f vertex[3];
  float weight[3];
};

// What the caller makes of a crossing: recorded only (the walk goes on as before), the closest
// so far (the walk narrows to it), or the end of the walk (any hit).
enum class CrossingUse { Recorded, Closest, Stop };

// The ray (`window`: its origin in world space, its interval this window) against the subtree at
// `start` of lattice L's BVH; `wray` is the ray's shear (its origin is replaced by the ray's in
// the lattice's frame). `onCrossing(const LatticeCrossing&)` says what each crossing is for.
// Returns whether a crossing was kept (Closest or Stop). Inlined into the engine's callers: the
// innermost loop (called out of line it cost 10-15% of the rays/s). kCount: adds the BVH nodes
// it visits, the triangles it tests and the vertices it blends to `counts`.
template <bool kCount = false, typename OnCrossing>
[[gnu::always_inline]] inline bool intersectGeomorphLattice(const LevelLattice& L, uint32_t start, const Ray& window,
                                                            Vec3f invDir, WatertightRay wray, const LatticeBlend& blend,
                                                            OnCrossing&& onCrossing, TraversalCountsIf<kCount> counts = {}) {
  const int row = L.row();
  float limit = window.tMax;
  bool kept = false;
  // The ray in the lattice's frame: boxes, blend projections and triangles all see this origin.
  const Vec3f localOrigin = window.origin - L.origin;
  Ray local = window;
  local.origin = localOrigin;
  wray.origin = localOrigin;  // the shear depends on the direction alone
  float e0, e1;
  if (!intersectBox(L.nodes[start].box, local, invDir, limit, &e0, &e1)) return false;
  // Both children are tested at their parent and pushed far first, so boxes are tested once
  // and the nearer child is walked first; an entry behind the closest hit is skipped.
  struct Entry {
    int node;
    float tEnter;
  };
  Entry stack[64];
  int top = 0;
  stack[top++] = {int(start), e0};
  while (top > 0) {
    const Entry entry = stack[--top];
    if (entry.tEnter > limit) continue;
    if constexpr (kCount) counts->latticeNodes.add(1);
    const LatticeNode& node = L.nodes[entry.node];
    if (node.right >= 0) {
      const int left = entry.node + 1;
      float l0, l1, r0, r1;
      const bool hitLeft = intersectBox(L.nodes[left].box, local, invDir, limit, &l0, &l1);
      const bool hitRight = intersectBox(L.nodes[node.right].box, local, invDir, limit, &r0, &r1);
      if (hitLeft && hitRight) {
        if (l0 <= r0) { stack[top++] = {node.right, r0}; stack[top++] = {left, l0}; }
        else { stack[top++] = {left, l0}; stack[top++] = {node.right, r0}; }
      } else if (hitLeft) {
        stack[top++] = {left, l0};
      } else if (hitRight) {
        stack[top++] = {node.right, r0};
      }
      continue;
    }
    // The leaf's vertices (at most 3 x 3), customised for this ray.
    Vec3f v[9];
    float w[9];
    const int du = node.u1 - node.u0 + 1;
    for (int j = node.v0; j <= node.v1; ++j)
      for (int i = node.u0; i <= node.u1; ++i) {
        const int src = j * row + i, dst = (j - node.v0) * du + (i - node.u0);
        const Vec3f fineV = L.position[src];
        if (!blend.on) {
          v[dst] = fineV;
          w[dst] = 1;
          continue;
        }
        if constexpr (kCount) counts->blends.add(1);
        w[dst] = blend.lod->weight(blend.lod->project(fineV, localOrigin), blend.invCoarseScale2);
        v[dst] = blendVertex(fineV, L.coarsePosition[src], w[dst]);
      }
    for (int cv = node.v0; cv < node.v1; ++cv)
      for (int cu = node.u0; cu < node.u1; ++cu) {
        const int i00 = (cv - node.v0) * du + (cu - node.u0);
        const int corner[2][3] = {{i00, i00 + 1, i00 + du + 1}, {i00, i00 + du + 1, i00 + du}};
        for (int tri = 0; tri < 2; ++tri) {
          const int* c = corner[tri];
          LatticeCrossing x;
          if constexpr (kCount) counts->triangles.add(1);
          if (!intersectTriangle(wray, v[c[0]], v[c[1]], v[c[2]], window.tMin, limit, &x.hit)) continue;
          x.cellU = cu, x.cellV = cv, x.triangle = tri;
          for (int a = 0; a < 3; ++a) x.vertex[a] = v[c[a]], x.weight[a] = w[c[a]];
          switch (onCrossing(x)) {
            case CrossingUse::Recorded: break;
            case CrossingUse::Closest: kept = true, limit = x.hit.t; break;
            case CrossingUse::Stop: return true;
          }
        }
      }
  }
  return kept;
}

}  // namespace razor
