// A kD-tree over primitive boxes (here: grids), built top-down with the surface area
// heuristic from sorted split candidates (Wald and Havran 2006 style, O(N log^2 N)). Nodes are
// 8-byte records (Wald et al. 2001). A test oracle (razor/testing/): the plain eager tree under
// UniformGridEngine, and a brute-force check's index in the tests. The renderer's tree is the
// lazy multi-scale one (razor/accel/lazy_kdtree.h; its eager sorting build is the variants'
// reference).
#pragma once

#include <cstdint>
#include <vector>

#include "razor/core/ray.h"
#include "razor/geometry/grid.h"
#include "razor/intersect/box.h"

namespace razor {

struct KdNode {
  union {
    float split;               // interior
    uint32_t firstPrimitive;   // leaf: into KdTree::primitives
  };
  // Bits 0-1: split axis (0..2), or 3 for a leaf. Bits 2-31: the index of the child above the
  // plane (the one below is the next node), or a leaf's primitive count.
  uint32_t bits;
  bool isLeaf() const { return (bits & 3) == 3; }
  int axis() const { return int(bits & 3); }
  uint32_t aboveChild() const { return bits >> 2; }
  uint32_t primitiveCount() const { return bits >> 2; }
};
static_assert(sizeof(KdNode) == 8);

struct KdBuildSettings {
  float traversalCost = 1;
  float intersectionCost = 4;  // a grid costs a few box tests and triangles
  float emptyBonus = 0.5f;
  int maxPrimitivesInLeaf = 1;
  int maxDepth = 0;  // 0: 8 + 1.3 log2(N)
};

struct KdStats {
  uint32_t nodes = 0, leaves = 0, emptyLeaves = 0, maxDepth = 0;
  uint64_t primitiveReferences = 0;
  double sahCost = 0;  // expected cost of a random ray through the root box
};

class KdTree {
 public:
  void build(const std::vector<Bounds3f>& primitiveBounds, const KdBuildSettings& settings = {});
  const Bounds3f& bounds() const { return bounds_; }
  const KdStats& stats() const { return stats_; }
  size_t memoryBytes() const {
    return nodes_.capacity() * sizeof(KdNode) + primitives_.capacity() * sizeof(uint32_t);
  }

  // Closest hit: `test(primitive, tMax)` intersects one primitive and returns the distance of
  // a hit closer than tMax, or +inf. Visits leaves front to back and stops once the closest
  // hit lies before the next node.
  template <typename PrimitiveTest>
  float intersect(const Ray& ray, const Vec3f& invDir, PrimitiveTest&& test) const;
  // Any hit: `test(primitive)` returns true when the primitive blocks the ray.
  template <typename PrimitiveTest>
  bool occluded(const Ray& ray, const Vec3f& invDir, PrimitiveTest&& test) const;

 private:
  // The build caps depth below this, so the traversal stack cannot overflow.
  static constexpr int kMaxTraversalDepth = 64;
  template <typename LeafVisitor>
  void walk(const Ray& ray, const Vec3f& invDir, float* limit, LeafVisitor&& visitLeaf) const;

  // A subtree built on its own (possibly by another thread) and spliced into its parent.
  struct Subtree {
    std::vector<KdNode> nodes;
    std::vector<uint32_t> primitives;
    KdStats stats;
    void append(const Subtree& child);  // relocates the child's indices
  };
  struct Split {
    int axis = -1;
    float position = 0;
    float cost = kInfinity;
  };
  Split findSplit(const std::vector<uint32_t>& prims, const Bounds3f& box,
                  const std::vector<Bounds3f>& primBounds) const;
  void buildSubtree(std::vector<uint32_t>& prims, const Bounds3f& box, int depth, int badRefines,
                    const std::vector<Bounds3f>& primBounds, Subtree* out) const;
  void computeSahCost();

  std::vector<KdNode> nodes_;
  std::vector<uint32_t> primitives_;
  Bounds3f bounds_;
  KdBuildSettings settings_;
  KdStats stats_;
  int maxDepth_ = 0;
};

// ---------------------------------------------------------------------------------------------
// Traversal

namespace detail {
struct KdTodo {
  uint32_t node;
  float tMin, tMax;
};
// Splitting a ray's interval at a plane: widen each side by a few ulps so that rounding of the
// plane distance cannot drop a primitive that straddles the plane.
constexpr float kPlaneSlack = 2 * gamma(3);
}  // namespace detail

// Walks the leaves a ray meets, front to back. `visitLeaf(prims, count, limit)` lowers `limit`
// to the closest hit found so far; the walk stops once the next node starts beyond it.
template <typename LeafVisitor>
void KdTree::walk(const Ray& ray, const Vec3f& invDir, float* limit, LeafVisitor&& visitLeaf) const {
  float tMin, tMax;
  if (nodes_.empty() || !intersectBox(bounds_, ray, invDir, ray.tMax, &tMin, &tMax)) return;
  detail::KdTodo todo[kMaxTraversalDepth];
  int top = 0;
  uint32_t index = 0;
  while (*limit >= tMin) {
    const KdNode& node = nodes_[index];
    if (!node.isLeaf()) {
      const int axis = node.axis();
      const float tPlane = (node.split - ray.origin[axis]) * invDir[axis];
      const bool belowFirst = ray.origin[axis] < node.split ||
                              (ray.origin[axis] == node.split && ray.direction[axis] <= 0);
      const uint32_t first = belowFirst ? index + 1 : node.aboveChild();
      const uint32_t second = belowFirst ? node.aboveChild() : index + 1;
      if (tPlane > tMax * (1 + detail::kPlaneSlack) || tPlane <= 0 || std::isnan(tPlane)) {
        index = first;
      } else if (tPlane < tMin * (1 - detail::kPlaneSlack)) {
        index = second;
      } else {
        todo[top++] = {second, tPlane * (1 - detail::kPlaneSlack), tMax};
        index = first;
        tMax = tPlane * (1 + detail::kPlaneSlack);
      }
      continue;
    }
    visitLeaf(&primitives_[node.firstPrimitive], node.primitiveCount(), limit);
    if (top == 0) return;
    --top;
    index = todo[top].node;
    tMin = todo[top].tMin;
    tMax = todo[top].tMax;
  }
}

template <typename PrimitiveTest>
float KdTree::intersect(const Ray& ray, const Vec3f& invDir, PrimitiveTest&& test) const {
  float closest = ray.tMax;
  bool found = false;
  walk(ray, invDir, &closest, [&](const uint32_t* prims, uint32_t n, float* limit) {
    for (uint32_t i = 0; i < n; ++i) {
      float t = test(prims[i], *limit);
      if (t < *limit) { *limit = t; found = true; }
    }
  });
  return found ? closest : kInfinity;
}

template <typename PrimitiveTest>
bool KdTree::occluded(const Ray& ray, const Vec3f& invDir, PrimitiveTest&& test) const {
  float limit = ray.tMax;
  bool blocked = false;
  walk(ray, invDir, &limit, [&](const uint32_t* prims, uint32_t n, float* lim) {
    for (uint32_t i = 0; i < n && !blocked; ++i) blocked = test(prims[i]);
    if (blocked) *lim = -kInfinity;  // ends the walk
  });
  return blocked;
}

}  // namespace razor
