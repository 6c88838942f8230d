// SIMD ray packets through MultiresEngine (issue 4 item 5): W rays walk the frame's kD-tree
// together (LazyKdTree::walkPacket), and each patch a leaf holds is tested against all the
// lanes that reach it at once: the patch's box, its lattice BVH, the blend weights of each
// vertex and the geomorphed triangles, W lanes per instruction. Per lane everything is what the
// scalar query (multires_query.h) does for that ray: its segments and their widened windows,
// its mailbox, its own weights (a geomorphed triangle differs from ray to ray). The lattice
// kernel (intersect/geomorph_packet.h) mirrors the scalar one operation for operation, so each
// lane computes the scalar trace's bits; only the order in which a packet visits lattice nodes
// follows the majority of its lanes, which matters only for two triangles at exactly the same
// distance. kCount (MultiresSettings::countTraversal): the counting twin, each step counted once
// for the lanes it serves.
// Internal to the engine, as multires_query.h: the packet entry points instantiate it without
// counting (multires_packets.cpp), the counting twins with (multires_counting.cpp).
#pragma once

#include <algorithm>
#include <bit>
#include <new>

#include "razor/accel/multires_engine.h"
#include "razor/accel/multires_query.h"
#include "razor/core/lanes.h"
#include "razor/intersect/geomorph_packet.h"

namespace razor {

template <int W, bool kAnyHit, bool kCount>
struct MultiresEngine::PacketQuery {
  using L = Lanes<W>;
  using F = typename L::F;
  using I = typename L::I;
  using Mask = typename L::Mask;
  using Q = Query<kAnyHit>;

  const MultiresEngine& engine;
  // Lanes as the kD walk sees them; `limit` is each lane's closest hit so far (any hit: -inf
  // once the lane is blocked, which ends its walk).
  LazyKdTree::Packet<W> packet;
  int ray[W];  // lane -> index of its ray in the caller's arrays
  // The scalar query of each lane (segments, windows, mailbox), placed in `storage`: a query is
  // large and trivially destructible, and only usable rays get one.
  alignas(Q) unsigned char storage[W][sizeof(Q)];
  Q* query[W];
  // Each lane's closest hit, placed in `hitStorage` for the usable rays only (as the queries:
  // a default Hit array was cleared as a whole, a memset per packet).
  alignas(Hit) unsigned char hitStorage[W][sizeof(Hit)];
  Hit* hit[W];
  Mask blocked = 0;  // any hit: lanes found blocked
  bool geomorph = false;
  // Lane-wise copies of what the kernels read beyond the packet's rays: their shear (triangle
  // test; its origins are set per lattice, in the lattice's frame) and their RayLod (blend
  // weights).
  WatertightRays<W> wray;
  RayLodLanes<W> lod;
  [[no_unique_address]] TraversalCountsIf<kCount> counts{};  // the thread's record of the rays' type

  // Lanes for rays[first, first + count) (count <= W), the unusable rays left out. What each
  // lane's scalar query derives from its ray (RaySetup) is computed for all lanes at once
  // (setUpLanes); each query then makes its own segments.
  PacketQuery(const MultiresEngine& e, const Ray* rays, const RayDifferential* diffs, int first, int count)
      : engine(e) {
    const RayDifferential* diff[W];
    for (int k = 0; k < count; ++k) {
      const Ray& r = rays[first + k];
      if (!Q::usable(r) || e.tree_.empty()) continue;
      const int i = packet.count++;
      ray[i] = first + k;
      diff[i] = &diffs[first + k];
      for (int a = 0; a < 3; ++a) packet.origin[a][i] = r.origin[a], packet.direction[a][i] = r.direction[a];
      packet.tMin[i] = r.tMin;
      packet.tMax[i] = packet.limit[i] = r.tMax;
    }
    packet.clearUnusedLanes();
    const Mask inScene = setUpLanes(diff);
    for (int i = 0; i < packet.count; ++i) {
      const Ray& r = rays[ray[i]];
      RaySetup setup;
      for (int a = 0; a < 3; ++a) setup.invDir[a] = packet.inverse[a][i];
      setup.wray = wray.lane[i];
      setup.lod = lod.lane(i, r.origin, r.direction, diff[i]->originScale, e.scales_);
      setup.inScene = (inScene >> i) & 1;
      setup.sceneEnter = sceneEnter[i], setup.sceneExit = sceneExit[i];
      hit[i] = new (hitStorage[i]) Hit;
      query[i] = new (storage[i]) Q(e, r, setup, e.settings_.fixedLevel, hit[i]);
      geomorph = query[i]->geomorph;  // the same for every lane: the frame's mode
      packet.windows[i] = query[i]->windows();
    }
  }

  // RaySetup for every lane as vector steps, the scalar operations in the scalar order (lane for
  // lane the bits of RaySetup(engine, ray, diff)): reciprocal directions into the packet, the
  // shears, the levels of detail and each lane's interval in the scene's box (returns the lanes
  // that meet it).
  Mask setUpLanes(const RayDifferential* const* diff) {
    const int n = packet.count;
    F o[3], d[3], inverse[3];
    load(packet.origin, o);
    load(packet.direction, d);
    for (int a = 0; a < 3; ++a) {
      inverse[a] = 1.f / d[a];  // reciprocal(); lanes past count: 1 / 0, cleared below
      L::store(packet.inverse[a], inverse[a]);
    }
    for (int i = n; i < W; ++i)
      for (int a = 0; a < 3; ++a) packet.inverse[a][i] = 0;
    wray.set(o, d, n);
    lod.set(d, diff, n);
    F enter, exit;
    const Mask used = (Mask(1) << n) - 1;
    const Mask inScene = boxLanes<W>(engine.tree_.bounds(), o, inverse, L::load(packet.tMin), L::load(packet.tMax),
                                     used, &enter, &exit);
    L::store(sceneEnter, enter);
    L::store(sceneExit, exit);
    return inScene;
  }
  alignas(64) float sceneEnter[W], sceneExit[W];

  F limit() const { return L::load(packet.limit); }

  // One of the packet's per-axis arrays (origins in world space, directions, their
  // reciprocals), loaded.
  static void load(const float (&lanes)[3][W], F* out) {
    for (int a = 0; a < 3; ++a) out[a] = L::load(lanes[a]);
  }

  // The lanes of `m` whose rays test `key` for the first time (each lane's mailbox).
  Mask firstVisits(uint64_t key, Mask m) {
    Mask live = 0;
    for (Mask k = m; k; k &= k - 1)
      if (query[std::countr_zero(k)]->firstVisit(key)) live |= k & -k;
    return live;
  }

  // Query::testPatch for the lanes in `m`.
  void testPatch(uint32_t patch, Mask m, int lastLevel) {
    m = firstVisits(Q::patchKey(patch, lastLevel), m);
    if (!m) return;
    testSegments(engine.hierarchy_->patchBounds(patch), Vec3f(0.f), m, [&](int fine) { return fine <= lastLevel; },
                 [&](int fine) { return engine.slot(patch, fine); },
                 [&](int fine) { return engine.readySlot(patch, fine); }, 0);
  }

  // Query::testGrid for the lanes in `m`.
  void testGrid(const Grid& g, Mask m) {
    m = firstVisits(Q::gridKey(g), m);
    if (!m) return;
    const Slot s = engine.slot(g.patch, g.level);
    testSegments(s.lattice->nodes[g.node].box, s.lattice->origin, m, [&](int fine) { return fine == g.level; },
                 [&](int) { return s; }, [](int) { return Slot{}; }, g.node);
  }

  // For the lanes in `m`: each lane's segments of the levels `serves` accepts whose windows
  // overlap its part of `box`, in order, each against the lattice `slotOf(level)` (its BVH's
  // subtree at `start`); lanes whose next segment has the same level are tested together, each
  // lane's run of segments that show it the same surface as one window (Query::lastSharing).
  template <typename Serves, typename SlotOf, typename ReadyOf>
  void testSegments(const Bounds3f& box, Vec3f frame, Mask m, Serves&& serves, SlotOf&& slotOf, ReadyOf&& readyOf,
                    uint32_t start) {
    F enter, exit, o[3], inverse[3];
    load(packet.origin, o);
    load(packet.inverse, inverse);
    for (int a = 0; a < 3; ++a) o[a] = o[a] - frame[a];  // Query::originIn, lane-wise
    const Mask live = boxLanes<W>(box, o, inverse, L::load(packet.tMin), kAnyHit ? L::load(packet.tMax) : limit(), m,
                                  &enter, &exit);
    if constexpr (kCount) {
      counts->boxesTested.add(uint64_t(std::popcount(m)));
      if (live) counts->boxesPassed.add(uint64_t(std::popcount(live)));
    }
    int next[W];
    // The lane's first segment from k on whose window overlaps [enter, exit], if any.
    auto advance = [&](int i, int k) {
      const Q& q = *query[i];
      while (k < q.n && (q.hi[k] < enter[i] || !serves(q.segs[k].fine))) ++k;
      next[i] = k;
      return k < q.n && !(q.lo[k] > exit[i]);
    };
    Mask pending = 0;
    for (Mask k = live; k; k &= k - 1)
      if (advance(std::countr_zero(k), 0)) pending |= Mask(1) << std::countr_zero(k);
    while (pending) {
      const int fine = query[std::countr_zero(pending)]->segs[next[std::countr_zero(pending)]].fine;
      alignas(64) float lo[W]{}, hi[W]{};
      Mask group = 0;
      const Slot made = readyOf(fine);
      for (Mask k = pending; k; k &= k - 1) {
        const int i = std::countr_zero(k);
        const Q& q = *query[i];
        const int s = next[i];
        if (q.segs[s].fine != fine) continue;
        group |= Mask(1) << i;
        const int last = made.lattice ? q.lastSharing(s, exit[i], made, serves, readyOf) : s;
        lo[i] = q.lo[s];
        hi[i] = std::min(q.hi[last], kAnyHit ? q.ray.tMax : packet.limit[i]);
        if (!advance(i, last + 1)) pending &= ~(Mask(1) << i);
      }
      group &= L::mask(L::load(hi) > L::load(lo));
      if (group) {
        if constexpr (kCount) counts->windows.add(uint64_t(std::popcount(group)));
        testLattice(slotOf(fine), L::load(lo), L::load(hi), group, fine - 1, start);
      }
      pending &= ~blocked;
    }
  }

  // Query::testLattice for the lanes in `m`, each within its window [lo, hi]
  // (intersect/geomorph_packet.h).
  [[gnu::always_inline]] void testLattice(Slot s, F lo, F hi, Mask m, int coarseLevel, uint32_t start) {
    const LevelLattice& lattice = *s.lattice;
    const bool blend = geomorph && !s.identity;
    const float invCoarseScale2 = blend ? 1 / engine.scales_.scale2[coarseLevel] : 0.f;
    F origin[3], direction[3], inverse[3];
    load(packet.origin, origin);
    load(packet.direction, direction);
    load(packet.inverse, inverse);
    const LatticeLanes<W> rays{origin, direction, inverse, &wray, &lod};
    intersectGeomorphLatticePacket<W, kAnyHit, kCount>(
        lattice, start, rays, blend, invCoarseScale2, lo, hi, m, &blocked, [&](const LatticeLaneCrossings<W>& x) {
          for (Mask k = x.lanes; k; k &= k - 1) {
            const int i = std::countr_zero(k);
            if (kAnyHit) {
              packet.limit[i] = -kInfinity;
              continue;
            }
            Hit& h = *hit[i];
            h.t = packet.limit[i] = x.t[i];
            h.b0 = x.b0[i], h.b1 = x.b1[i], h.b2 = x.b2[i];
            h.lattice = &lattice;
            h.cellU = uint16_t(x.cellU);
            h.cellV = uint16_t(x.cellV);
            h.triangle = uint8_t(x.triangle);
            for (int a = 0; a < 3; ++a) {
              h.weight[a] = (*x.weight[a])[i];
              h.vertex[a] = Vec3f(x.vertex[a][0][i], x.vertex[a][1][i], x.vertex[a][2][i]);
            }
          }
        },
        counts);
  }
};

template <int W, bool kAnyHit, bool kCount>
void MultiresEngine::tracePackets(const Ray* rays, const RayDifferential* diffs, int count, bool* result,
                                  SurfaceHit* hits) const {
  using P = PacketQuery<W, kAnyHit, kCount>;
  ThreadData& thread = threads_.local();
  LazyKdTree::PacketCounters& counters = thread.packets;
  TraversalCountsIf<kCount> counts{};
  if constexpr (kCount) {
    counts = &thread.traversal[tracedRayType()];
    counts->rays += uint64_t(count);
  }
  const LazyKdTree& tree = treeForThisThread();
  for (int first = 0; first < count; first += W) {
    const int n = std::min(W, count - first);
    for (int k = 0; k < n; ++k) result[first + k] = false;
    if constexpr (kCount) ++counts->packets;
    P p(*this, rays, diffs, first, n);
    p.counts = counts;
    if (p.packet.count == 0) continue;
    auto visitLeaf = [&](const uint32_t* prims, uint32_t primCount, const uint32_t* masks, const LeafLevels& levels) {
      for (uint32_t k = 0; k < primCount; ++k) {
        const uint32_t lanes = masks[k] & ~p.blocked;
        if (!lanes) continue;
        if (levels.grids) p.testGrid(grid(prims[k]), lanes);
        else p.testPatch(prims[k], lanes, levels.last);
      }
    };
    if constexpr (kCount) tree.walkPacket<W>(p.packet, visitLeaf, &counters, counts);
    else tree.walkPacket<W>(p.packet, visitLeaf, &counters);
    for (int i = 0; i < p.packet.count; ++i) {
      const int r = p.ray[i];
      if (kAnyHit) {
        result[r] = (p.blocked >> i) & 1;
      } else if (p.hit[i]->lattice) {
        result[r] = true;
        hits[r] = surfaceHit(rays[r], *p.hit[i]);
      }
    }
  }
}

// Packets of settings().packetWidth lanes, or (any other width) ray by ray.
template <bool kAnyHit, bool kCount>
void MultiresEngine::tracePacketsOfWidth(const Ray* rays, const RayDifferential* diffs, int count, bool* result,
                                         SurfaceHit* hits) const {
  switch (settings_.packetWidth) {
    case 4: return tracePackets<4, kAnyHit, kCount>(rays, diffs, count, result, hits);
    case 8: return tracePackets<8, kAnyHit, kCount>(rays, diffs, count, result, hits);
    case 16: return tracePackets<16, kAnyHit, kCount>(rays, diffs, count, result, hits);
  }
  if constexpr (kAnyHit) Accelerator::occludedPacket(rays, diffs, count, result);
  else Accelerator::intersectPacket(rays, diffs, count, hits, result);
}

}  // namespace razor
