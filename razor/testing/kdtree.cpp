#include "razor/testing/kdtree.h"

#include <tbb/task_group.h>

#include <algorithm>
#include <cmath>

namespace razor {

namespace {

struct SplitEdge {
  float t;
  bool start;
  bool operator<(const SplitEdge& b) const {
    // At equal positions ends come first, so a primitive ending at the plane goes below it.
    return t == b.t ? (!start && b.start) : t < b.t;
  }
};

// Subtrees with more primitives than this build their two children in parallel.
constexpr size_t kParallelBuildThreshold = 4096;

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
  Subtree tree;
  buildSubtree(prims, bounds_, 0, 0, primitiveBounds, &tree);
  nodes_ = std::move(tree.nodes);
  primitives_ = std::move(tree.primitives);
  stats_ = tree.stats;
  stats_.nodes = uint32_t(nodes_.size());
  computeSahCost();
}

void KdTree::computeSahCost() {
  // Expected cost of a ray through the root box, for tree-quality comparisons between builders.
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

void KdTree::Subtree::append(const Subtree& child) {
  const uint32_t nodeOffset = uint32_t(nodes.size()), primOffset = uint32_t(primitives.size());
  for (KdNode node : child.nodes) {
    if (node.isLeaf()) node.firstPrimitive += primOffset;
    else node.bits = ((node.aboveChild() + nodeOffset) << 2) | uint32_t(node.axis());
    nodes.push_back(node);
  }
  primitives.insert(primitives.end(), child.primitives.begin(), child.primitives.end());
  stats.leaves += child.stats.leaves;
  stats.emptyLeaves += child.stats.emptyLeaves;
  stats.primitiveReferences += child.stats.primitiveReferences;
  stats.maxDepth = std::max(stats.maxDepth, child.stats.maxDepth);
}

KdTree::Split KdTree::findSplit(const std::vector<uint32_t>& prims, const Bounds3f& box,
                                const std::vector<Bounds3f>& primBounds) const {
  // Sweep the sorted box edges of each axis, largest extent first, for the cheapest plane.
  const int n = int(prims.size());
  const float invArea = 1 / box.surfaceArea();
  const Vec3f d = box.diagonal();
  Split best;
  std::vector<SplitEdge> edges(2 * n);
  int axis = maxDimension(d);
  for (int attempt = 0; attempt < 3; ++attempt, axis = (axis + 1) % 3) {
    for (int i = 0; i < n; ++i) {
      Bounds3f b = intersectBounds(primBounds[prims[i]], box);
      edges[2 * i] = {b.lower[axis], true};
      edges[2 * i + 1] = {b.upper[axis], false};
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
  return best;
}

void KdTree::buildSubtree(std::vector<uint32_t>& prims, const Bounds3f& box, int depth, int badRefines,
                          const std::vector<Bounds3f>& primBounds, Subtree* out) const {
  out->stats.maxDepth = std::max<uint32_t>(out->stats.maxDepth, depth);
  auto makeLeaf = [&] {
    KdNode leaf;
    leaf.firstPrimitive = uint32_t(out->primitives.size());
    leaf.bits = (uint32_t(prims.size()) << 2) | 3;
    out->primitives.insert(out->primitives.end(), prims.begin(), prims.end());
    out->nodes.push_back(leaf);
    out->stats.leaves++;
    if (prims.empty()) out->stats.emptyLeaves++;
    out->stats.primitiveReferences += prims.size();
  };
  const int n = int(prims.size());
  if (n <= settings_.maxPrimitivesInLeaf || depth >= maxDepth_) return makeLeaf();

  const Split best = findSplit(prims, box, primBounds);
  const float leafCost = settings_.intersectionCost * n;
  if (best.cost > leafCost) ++badRefines;
  if (best.axis < 0 || (best.cost > 4 * leafCost && n < 16) || badRefines == 3) return makeLeaf();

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
  Bounds3f boxBelow = box, boxAbove = box;
  boxBelow.upper[best.axis] = best.position;
  boxAbove.lower[best.axis] = best.position;

  const uint32_t index = uint32_t(out->nodes.size());
  out->nodes.push_back(KdNode{});
  uint32_t aboveIndex;
  if (size_t(n) > kParallelBuildThreshold) {
    // Both children at once, each into its own subtree, then spliced in order.
    Subtree below, above;
    tbb::task_group group;
    group.run([&] { buildSubtree(belowPrims, boxBelow, depth + 1, badRefines, primBounds, &below); });
    buildSubtree(abovePrims, boxAbove, depth + 1, badRefines, primBounds, &above);
    group.wait();
    out->append(below);
    aboveIndex = uint32_t(out->nodes.size());
    out->append(above);
  } else {
    buildSubtree(belowPrims, boxBelow, depth + 1, badRefines, primBounds, out);
    aboveIndex = uint32_t(out->nodes.size());
    buildSubtree(abovePrims, boxAbove, depth + 1, badRefines, primBounds, out);
  }
  out->nodes[index].split = best.position;
  out->nodes[index].bits = (aboveIndex << 2) | uint32_t(best.axis);
}

}  // namespace razor
