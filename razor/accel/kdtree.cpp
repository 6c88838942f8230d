#include "razor/accel/kdtree.h"

#include <algorithm>
#include <cmath>

namespace razor {

namespace {

struct SplitEdge {
  float t;
  uint32_t primitive;
  bool start;
  bool operator<(const SplitEdge& b) const {
    // At equal positions ends come first, so a primitive ending at the plane goes below it.
    return t == b.t ? (!start && b.start) : t < b.t;
  }
};

struct SplitChoice {
  int axis = -1;
  float position = 0;
  float cost = kInfinity;
};

}  // namespace

void KdTree::build(const std::vector<Bounds3f>& primitiveBounds, const KdBuildSettings& settings) {
  nodes_.clear();
  primitives_.clear();
  stats_ = {};
  settings_ = settings;
  bounds_ = Bounds3f();
  std::vector<uint32_t> prims;
  prims.reserve(primitiveBounds.size());
  for (uint32_t i = 0; i < primitiveBounds.size(); ++i) {
    if (primitiveBounds[i].empty() || !isFinite(primitiveBounds[i].lower) || !isFinite(primitiveBounds[i].upper))
      continue;  // nothing a ray could hit
    bounds_.extend(primitiveBounds[i]);
    prims.push_back(i);
  }
  if (prims.empty()) return;
  bounds_ = bounds_.conservative();
  const int n = int(prims.size());
  maxDepth_ = settings.maxDepth > 0 ? settings.maxDepth : int(8 + 1.3f * std::log2(float(n)));
  maxDepth_ = std::min(maxDepth_, kMaxTraversalDepth - 2);
  nodes_.reserve(2 * prims.size());
  buildNode(prims, bounds_, 0, 0, primitiveBounds);
  stats_.nodes = uint32_t(nodes_.size());
  // SAH cost of the finished tree, for tree-quality comparisons between builders.
  const float rootArea = bounds_.surfaceArea();
  std::vector<std::pair<uint32_t, Bounds3f>> stack{{0u, bounds_}};
  double cost = 0;
  while (!stack.empty()) {
    auto [index, box] = stack.back();
    stack.pop_back();
    const KdNode& node = nodes_[index];
    const double p = rootArea > 0 ? box.surfaceArea() / rootArea : 0;
    if (node.isLeaf()) {
      cost += p * settings_.intersectionCost * node.primitiveCount();
      continue;
    }
    cost += p * settings_.traversalCost;
    Bounds3f below = box, above = box;
    below.upper[node.axis()] = node.split;
    above.lower[node.axis()] = node.split;
    stack.push_back({index + 1, below});
    stack.push_back({node.aboveChild(), above});
  }
  stats_.sahCost = cost;
}

void KdTree::makeLeaf(const std::vector<uint32_t>& prims) {
  KdNode leaf;
  leaf.firstPrimitive = uint32_t(primitives_.size());
  leaf.bits = (uint32_t(prims.size()) << 2) | 3;
  primitives_.insert(primitives_.end(), prims.begin(), prims.end());
  nodes_.push_back(leaf);
  stats_.leaves++;
  if (prims.empty()) stats_.emptyLeaves++;
  stats_.primitiveReferences += prims.size();
}

void KdTree::buildNode(std::vector<uint32_t>& prims, const Bounds3f& box, int depth, int badRefines,
                       const std::vector<Bounds3f>& primBounds) {
  stats_.maxDepth = std::max<uint32_t>(stats_.maxDepth, depth);
  const int n = int(prims.size());
  if (n <= settings_.maxPrimitivesInLeaf || depth >= maxDepth_) {
    makeLeaf(prims);
    return;
  }

  // Sweep the sorted box edges of each axis, largest extent first, for the cheapest plane.
  const float invArea = 1 / box.surfaceArea();
  const Vec3f d = box.diagonal();
  const float leafCost = settings_.intersectionCost * n;
  SplitChoice best;
  std::vector<SplitEdge> edges(2 * n);
  int axis = maxDimension(d);
  for (int attempt = 0; attempt < 3; ++attempt, axis = (axis + 1) % 3) {
    for (int i = 0; i < n; ++i) {
      Bounds3f b = intersectBounds(primBounds[prims[i]], box);
      edges[2 * i] = {b.lower[axis], prims[i], true};
      edges[2 * i + 1] = {b.upper[axis], prims[i], false};
    }
    std::sort(edges.begin(), edges.end());
    int below = 0, above = n;
    const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
    for (int i = 0; i < 2 * n; ++i) {
      if (!edges[i].start) --above;
      const float t = edges[i].t;
      if (t > box.lower[axis] && t < box.upper[axis]) {
        const float areaBelow = 2 * (d[a1] * d[a2] + (t - box.lower[axis]) * (d[a1] + d[a2]));
        const float areaAbove = 2 * (d[a1] * d[a2] + (box.upper[axis] - t) * (d[a1] + d[a2]));
        const float pBelow = areaBelow * invArea, pAbove = areaAbove * invArea;
        const float bonus = (below == 0 || above == 0) ? settings_.emptyBonus : 0.f;
        const float cost = settings_.traversalCost +
                           settings_.intersectionCost * (1 - bonus) * (pBelow * below + pAbove * above);
        if (cost < best.cost) best = {axis, t, cost};
      }
      if (edges[i].start) ++below;
    }
    if (best.axis >= 0) break;  // found a plane on the widest axis that works
  }

  if (best.cost > leafCost) ++badRefines;
  if (best.axis < 0 || (best.cost > 4 * leafCost && n < 16) || badRefines == 3) {
    makeLeaf(prims);
    return;
  }

  std::vector<uint32_t> belowPrims, abovePrims;
  for (uint32_t p : prims) {
    Bounds3f b = intersectBounds(primBounds[p], box);
    if (b.lower[best.axis] < best.position) belowPrims.push_back(p);
    if (b.upper[best.axis] > best.position) abovePrims.push_back(p);
    // A primitive flat in the plane goes below (it is hit from either side at the plane).
    if (b.lower[best.axis] == best.position && b.upper[best.axis] == best.position) belowPrims.push_back(p);
  }
  prims.clear();
  prims.shrink_to_fit();

  const uint32_t index = uint32_t(nodes_.size());
  nodes_.push_back(KdNode{});
  Bounds3f boxBelow = box, boxAbove = box;
  boxBelow.upper[best.axis] = best.position;
  boxAbove.lower[best.axis] = best.position;
  buildNode(belowPrims, boxBelow, depth + 1, badRefines, primBounds);
  const uint32_t aboveIndex = uint32_t(nodes_.size());
  buildNode(abovePrims, boxAbove, depth + 1, badRefines, primBounds);
  nodes_[index].split = best.position;
  nodes_[index].bits = (aboveIndex << 2) | uint32_t(best.axis);
}

}  // namespace razor
