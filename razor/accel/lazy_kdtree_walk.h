// The lazy kD-tree's traversal (lazy_kdtree.h): the scalar walk front to back with a stack,
// expanding the lazy nodes it reaches, multi-scale leaves sending the ray on into finer levels'
// subtrees within its LevelWindows; the closest-hit and any-hit walks over it; and the packet walk
// (one node word fetched for W lanes, each lane visiting exactly its scalar walk's leaves).
// Included by lazy_kdtree.h: templates over the caller's leaf visitor.
#pragma once

#include <algorithm>
#include <bit>
#include <type_traits>

#include "razor/accel/lazy_kdtree.h"
#include "razor/intersect/box.h"

namespace razor {

namespace detail {
struct LazyKdTodo {
  uint32_t node;
  float tMin, tMax;
};
// Widen each side of a plane by a few ulps so that rounding of the plane distance
// cannot drop a primitive that straddles it.
constexpr float kLazyPlaneSlack = 2 * gamma(3);
// A walk's optional `counts`: none (no counting), or one TraversalCounts.
template <typename... Counts>
constexpr bool countsVisits() {
  static_assert(sizeof...(Counts) <= 1 && (std::is_same_v<Counts, TraversalCounts> && ...));
  return sizeof...(Counts) == 1;
}
// The one record of a counting walk.
template <typename... Counts>
TraversalCounts& countsRecord(Counts*... counts) {
  return *(counts, ...);
}
}  // namespace detail

template <typename LeafVisitor, typename... Counts>
void LazyKdTree::walk(const Ray& ray, const Vec3f& invDir, float* limit, const LevelWindows* windows,
                      LeafVisitor&& visitLeaf, Counts*... counts) const {
  float tMin, tMax;
  if (root_ == kNone || !intersectBox(bounds_, ray, invDir, ray.tMax, &tMin, &tMax)) return;
  // Everything the loop reads is copied to locals first: a node's word is an acquire load,
  // after which the compiler must reload any member or ray field from memory.
  const float origin[3] = {ray.origin.x, ray.origin.y, ray.origin.z};
  const float inverse[3] = {invDir.x, invDir.y, invDir.z};
  const float direction[3] = {ray.direction.x, ray.direction.y, ray.direction.z};
  walkFrom(root_, tMin, tMax, ray.tMin, origin, inverse, direction, limit, windows, visitLeaf, counts...);
}

template <typename Visit>
void LazyKdTree::visitPassing(const uint32_t* prims, const LeafBoxes* boxes, uint32_t count, const float origin[3],
                              const float inverse[3], float tMin, const float* limit, Visit&& visit) {
  uint32_t passing[kLeafChunk];
  for (uint32_t first = 0; first < count && *limit >= tMin; first += kLeafChunk) {
    const uint32_t end = std::min(count, first + kLeafChunk);
    if (!boxes) {
      visit(prims + first, end - first);
      continue;
    }
    uint32_t n = 0;
    for (uint32_t g = first / LeafBoxes::kGroup; g * LeafBoxes::kGroup < end; ++g)
      for (uint32_t m = boxes->hits(g, origin, inverse, tMin, *limit); m; m &= m - 1)
        passing[n++] = prims[g * LeafBoxes::kGroup + uint32_t(std::countr_zero(m))];
    if (n) visit(passing, n);
  }
}

template <int W, typename Visit>
void LazyKdTree::visitPassingLanes(const uint32_t* prims, const LeafBoxes* boxes, uint32_t count, uint32_t lanes,
                                   const Packet<W>& p, Visit&& visit) {
  uint32_t passing[kLeafChunk], masks[kLeafChunk];
  for (uint32_t first = 0; first < count && lanes; first += kLeafChunk) {
    const uint32_t end = std::min(count, first + kLeafChunk);
    if (!boxes) {
      std::fill(masks, masks + (end - first), lanes);
      visit(prims + first, end - first, masks);
    } else if (std::popcount(lanes) > kLanesPerBox) {
      // Box by box, all lanes at once (coherent packets: camera rays).
      using L = Lanes<W>;
      typename L::F origin[3], inverse[3];
      for (int a = 0; a < 3; ++a) origin[a] = L::load(p.origin[a]), inverse[a] = L::load(p.inverse[a]);
      const typename L::F t0 = L::load(p.tMin), t1 = L::load(p.limit);
      uint32_t n = 0;
      for (uint32_t j = first; j < end; ++j)
        if (const uint32_t m = boxes->lanesHit<W>(j, origin, inverse, t0, t1, lanes)) passing[n] = prims[j], masks[n++] = m;
      if (n) visit(passing, n, masks);
    } else {
      // Lane by lane, a group of boxes at once (the few lanes of a shadow or AO bundle).
      uint32_t of[kLeafChunk] = {};  // per primitive of the chunk: the lanes that meet its box
      for (uint32_t k = lanes; k; k &= k - 1) {
        const int i = std::countr_zero(k);
        const float origin[3] = {p.origin[0][i], p.origin[1][i], p.origin[2][i]};
        const float inverse[3] = {p.inverse[0][i], p.inverse[1][i], p.inverse[2][i]};
        for (uint32_t g = first / LeafBoxes::kGroup; g * LeafBoxes::kGroup < end; ++g)
          for (uint32_t m = boxes->hits(g, origin, inverse, p.tMin[i], p.limit[i]); m; m &= m - 1)
            of[g * LeafBoxes::kGroup + uint32_t(std::countr_zero(m)) - first] |= k & -k;
      }
      uint32_t n = 0;
      for (uint32_t j = 0; j < end - first; ++j)
        if (of[j]) passing[n] = prims[first + j], masks[n++] = of[j];
      if (n) visit(passing, n, masks);
    }
    // Lanes done with the leaf (any hit: blocked) test no further chunk.
    for (uint32_t k = lanes; k; k &= k - 1)
      if (!(p.limit[std::countr_zero(k)] >= p.tMin[std::countr_zero(k)])) lanes &= ~(k & -k);
  }
}

template <typename LeafVisitor, typename... Counts>
uint64_t LazyKdTree::walkFrom(uint32_t index, float tMin, float tMax, float rayTMin, const float origin[3], const float inverse[3],
                              const float direction[3], float* limit, const LevelWindows* windows,
                              LeafVisitor&& visitLeaf, Counts*... counts) const {
  constexpr bool kCount = detail::countsVisits<Counts...>();
  const Chunked<std::atomic<uint64_t>>& nodes = *nodes_;
  const Chunked<PlainLeaf>& leaves = *leaves_;
  detail::LazyKdTodo todo[kMaxTraversalDepth];
  int top = 0;
  uint64_t visited = 0, interior = 0;
  while (*limit >= tMin) {
    ++visited;
    uint64_t w = nodes[index].load(std::memory_order_acquire);
    if (isLazy(w)) w = expand(index);
    if (!isLeaf(w)) {
      if constexpr (kCount) ++interior;
      const int axis = axisOf(w);
      const float split = splitOf(w);
      const float tPlane = (split - origin[axis]) * inverse[axis];
      const bool belowFirst = origin[axis] < split || (origin[axis] == split && direction[axis] <= 0);
      const uint32_t below = childrenOf(w);
      const uint32_t first = belowFirst ? below : below + 1;
      const uint32_t second = belowFirst ? below + 1 : below;
      if (tPlane > tMax * (1 + detail::kLazyPlaneSlack) || tPlane <= 0 || std::isnan(tPlane)) {
        index = first;
      } else if (tPlane < tMin * (1 - detail::kLazyPlaneSlack)) {
        index = second;
      } else {
        todo[top++] = {second, tPlane * (1 - detail::kLazyPlaneSlack), tMax};
        index = first;
        tMax = tPlane * (1 + detail::kLazyPlaneSlack);
      }
      continue;
    }
    if (isMultiScale(w)) {
      const MultiScaleLeaf& leaf = (*multiScale_)[payloadOf(w)];
      if (leaf.count && (!windows || windows->asks(leaf.first, leaf.last, tMin, tMax))) {
        const LeafLevels levels{leaf.first, leaf.last, leaf.grids};
        visitPassing(leaf.primitives, leaf.boxes, leaf.count, origin, inverse, rayTMin, limit,
                     [&](const uint32_t* prims, uint32_t n) { visitLeaf(prims, n, limit, levels); });
      }
      // The ray's part that needs finer levels than this leaf's goes on into their subtree.
      float lo = tMin, hi = tMax;
      if (leaf.finer != kNone && windows && windows->finer(leaf.last, &lo, &hi) && *limit >= lo) {
        index = leaf.finer;
        tMin = lo;
        tMax = hi;
        continue;
      }
    } else if (const uint32_t n = countOf(w)) {
      const PlainLeaf& leaf = leaves[payloadOf(w)];
      visitPassing(leaf.primitives, leaf.boxes, n, origin, inverse, rayTMin, limit,
                   [&](const uint32_t* prims, uint32_t k) { visitLeaf(prims, k, limit, LeafLevels{}); });
    }
    if (top == 0) break;
    --top;
    index = todo[top].node;
    tMin = todo[top].tMin;
    tMax = todo[top].tMax;
  }
  if constexpr (kCount) {
    // One lane each: a single ray, or a packet's lane walking on alone.
    TraversalCounts& c = detail::countsRecord(counts...);
    c.kdInterior.steps += interior, c.kdInterior.lanes += interior;
    c.kdLeaves.steps += visited - interior, c.kdLeaves.lanes += visited - interior;
  }
  return visited;
}

template <typename PrimitiveTest>
float LazyKdTree::intersect(const Ray& ray, const Vec3f& invDir, PrimitiveTest&& test) const {
  float closest = ray.tMax;
  bool found = false;
  walk(ray, invDir, &closest, nullptr, [&](const uint32_t* prims, uint32_t n, float* limit, const LeafLevels&) {
    for (uint32_t i = 0; i < n; ++i) {
      const float t = test(prims[i], *limit);
      if (t < *limit) { *limit = t; found = true; }
    }
  });
  return found ? closest : kInfinity;
}

template <typename PrimitiveTest>
bool LazyKdTree::occluded(const Ray& ray, const Vec3f& invDir, PrimitiveTest&& test) const {
  float limit = ray.tMax;
  bool blocked = false;
  walk(ray, invDir, &limit, nullptr, [&](const uint32_t* prims, uint32_t n, float* lim, const LeafLevels&) {
    for (uint32_t i = 0; i < n && !blocked; ++i) blocked = test(prims[i]);
    if (blocked) *lim = -kInfinity;  // ends the walk
  });
  return blocked;
}

template <int W, typename LeafVisitor, typename... Counts>
void LazyKdTree::walkPacket(Packet<W>& p, LeafVisitor&& visitLeaf, PacketCounters* counters, Counts*... counts) const {
  constexpr bool kCount = detail::countsVisits<Counts...>();
  if (root_ == kNone || p.count <= 0) return;
  // Per-lane steps are W-wide vector operations (core/lanes.h); lanes outside the mask compute
  // values nobody reads. The lanes' current intervals stay in registers (lo, hi) and the stack
  // holds vectors: a node step stores nothing but what waits on the stack.
  using L = Lanes<W>;
  using Mask = typename L::Mask;
  using VF = typename L::F;
  using VI = typename L::I;
  auto load = L::load;
  auto laneMask = L::mask;
  struct Todo {
    VF tMin, tMax;
    uint32_t node;
    Mask mask;
  };
  Mask mask = 0;
  VF lo = L::splat(0.f), hi = L::splat(0.f);
  for (int i = 0; i < p.count; ++i) {
    Ray r;
    r.origin = {p.origin[0][i], p.origin[1][i], p.origin[2][i]};
    r.tMin = p.tMin[i];
    const Vec3f inv{p.inverse[0][i], p.inverse[1][i], p.inverse[2][i]};
    float t0, t1;
    if (intersectBox(bounds_, r, inv, p.tMax[i], &t0, &t1)) mask |= Mask(1) << i, lo[i] = t0, hi[i] = t1;
  }
  if (!mask) return;
  const Chunked<std::atomic<uint64_t>>& nodes = *nodes_;
  const Chunked<PlainLeaf>& leaves = *leaves_;
  constexpr float kUp = 1 + detail::kLazyPlaneSlack, kDown = 1 - detail::kLazyPlaneSlack;
  uint64_t visits = 0, activeLanes = 0, singleLaneVisits = 0;
  Todo todo[kMaxTraversalDepth];
  int top = 0;
  uint32_t index = root_;
  for (;;) {
    // As the scalar walk's loop condition: a lane whose closest hit lies before this node's
    // interval is done with it.
    mask &= laneMask(load(p.limit) >= lo);
    if (std::has_single_bit(mask)) {
      // One lane left in this subtree: it goes on alone, as a single ray (the same leaves; a
      // vector step per node would cost W lanes for one).
      const int i = std::countr_zero(mask);
      const float origin[3] = {p.origin[0][i], p.origin[1][i], p.origin[2][i]};
      const float inverse[3] = {p.inverse[0][i], p.inverse[1][i], p.inverse[2][i]};
      const float direction[3] = {p.direction[0][i], p.direction[1][i], p.direction[2][i]};
      uint32_t masks[kLeafChunk];  // walkFrom visits at most kLeafChunk primitives at a time
      const uint64_t visited = walkFrom(
          index, lo[i], hi[i], p.tMin[i], origin, inverse, direction, &p.limit[i], p.windows[i],
          [&](const uint32_t* prims, uint32_t n, float*, const LeafLevels& levels) {
            std::fill(masks, masks + n, mask);
            visitLeaf(prims, n, masks, levels);
          },
          counts...);
      visits += visited;
      activeLanes += visited;
      singleLaneVisits += visited;
    } else if (mask) {
      ++visits;
      activeLanes += uint64_t(std::popcount(mask));
      uint64_t w = nodes[index].load(std::memory_order_acquire);
      if (isLazy(w)) w = expand(index);
      if constexpr (kCount) {
        TraversalCounts& c = detail::countsRecord(counts...);
        (isLeaf(w) ? c.kdLeaves : c.kdInterior).add(uint64_t(std::popcount(mask)));
      }
      if (!isLeaf(w)) {
        const int axis = axisOf(w);
        const float split = splitOf(w);
        const uint32_t below = childrenOf(w);
        // Per lane, the scalar walk's decision (first child only, second only, or both with
        // the plane's slack), sorted into the two children by the side the lane starts on.
        const VF o = load(p.origin[axis]), dir = load(p.direction[axis]);
        const VF tPlane = (VF{} + split - o) * load(p.inverse[axis]);
        const VI belowFirst = (o < split) | ((o == split) & (dir <= 0.f));
        const VI firstOnly = (tPlane > hi * kUp) | (tPlane <= 0.f) | (tPlane != tPlane);
        const VI secondOnly = ~firstOnly & (tPlane < lo * kDown);
        const VI both = ~firstOnly & ~secondOnly;
        const VF firstMax = L::select(both, tPlane * kUp, hi);
        const VF secondMin = L::select(both, tPlane * kDown, lo);
        const Mask toBelow = mask & laneMask(L::select(belowFirst, ~secondOnly, ~firstOnly));
        const Mask toAbove = mask & laneMask(L::select(belowFirst, ~firstOnly, ~secondOnly));
        const int votes = 2 * std::popcount(mask & laneMask(belowFirst)) - std::popcount(mask);
        // The near child of most lanes first; the other waits on the stack.
        const bool belowNow = toBelow && (votes >= 0 || !toAbove);
        // The children's intervals: [lo, firstMax] for the near side, [secondMin, hi] for the far.
        const VF belowMin = L::select(belowFirst, lo, secondMin), belowMax = L::select(belowFirst, firstMax, hi);
        const VF aboveMin = L::select(belowFirst, secondMin, lo), aboveMax = L::select(belowFirst, hi, firstMax);
        const Mask laterMask = belowNow ? toAbove : toBelow;
        if (laterMask) {
          Todo& t = todo[top++];
          t.node = belowNow ? below + 1 : below;
          t.mask = laterMask;
          t.tMin = belowNow ? aboveMin : belowMin;
          t.tMax = belowNow ? aboveMax : belowMax;
        }
        lo = belowNow ? belowMin : aboveMin;
        hi = belowNow ? belowMax : aboveMax;
        index = belowNow ? below : below + 1;
        mask = belowNow ? toBelow : toAbove;
        continue;
      }
      if (isMultiScale(w)) {
        const MultiScaleLeaf& leaf = (*multiScale_)[payloadOf(w)];
        // The lanes that ask for one of the leaf's levels in their part of it (lane by lane:
        // multi-scale leaves are few beside the interior nodes).
        Mask asked = 0, finer = 0;
        alignas(64) float finerLo[W], finerHi[W];
        for (Mask k = mask; k; k &= k - 1) {
          const int i = std::countr_zero(k);
          const LevelWindows* lw = p.windows[i];
          if (!lw || lw->asks(leaf.first, leaf.last, lo[i], hi[i])) asked |= k & -k;
          finerLo[i] = lo[i], finerHi[i] = hi[i];
          if (leaf.finer != kNone && lw && lw->finer(leaf.last, &finerLo[i], &finerHi[i])) finer |= k & -k;
        }
        if (leaf.count && asked) {
          const LeafLevels levels{leaf.first, leaf.last, leaf.grids};
          visitPassingLanes<W>(leaf.primitives, leaf.boxes, leaf.count, asked, p,
                               [&](const uint32_t* prims, uint32_t n, const uint32_t* masks) { visitLeaf(prims, n, masks, levels); });
        }
        // Each lane's part that needs finer levels than this leaf's goes on into their subtree.
        for (Mask k = finer; k; k &= k - 1) {
          const int i = std::countr_zero(k);
          if (p.limit[i] >= finerLo[i]) lo[i] = finerLo[i], hi[i] = finerHi[i];
          else finer &= ~(k & -k);
        }
        if (finer) {
          mask = finer;
          index = leaf.finer;
          continue;
        }
      } else if (const uint32_t n = countOf(w)) {
        const PlainLeaf& leaf = leaves[payloadOf(w)];
        visitPassingLanes<W>(leaf.primitives, leaf.boxes, n, mask, p,
                             [&](const uint32_t* prims, uint32_t k, const uint32_t* masks) { visitLeaf(prims, k, masks, LeafLevels{}); });
      }
    }
    if (top == 0) break;
    const Todo& t = todo[--top];
    index = t.node;
    mask = t.mask;
    lo = t.tMin;
    hi = t.tMax;
  }
  ++counters->packets;
  counters->nodes += visits;
  counters->activeLanes += activeLanes;
  counters->singleLaneNodes += singleLaneVisits;
}

}  // namespace razor
