// MultiresEngine's per-ray machinery, shared by its scalar traversal (multires_engine.cpp) and
// its packets (multires_packet_query.h): a patch's lazy slot, the closest hit's record and the
// per-ray query that tests the patches a kD walk meets (the ray's level: geometry/lod.h; the
// geomorph kernels: intersect/geomorph*.h).
// Internal to the engine: nothing outside razor/accel includes it.
#pragma once

#include <algorithm>
#include <atomic>
#include <cmath>

#include "razor/accel/multires_engine.h"
#include "razor/intersect/box.h"
#include "razor/intersect/geomorph.h"

namespace razor {

// One patch at one level as a ray sees it: its lattice (null: not made yet) and whether it is
// intersected unblended (no coarser level, or the coarser level's own lattice).
struct MultiresEngine::Slot {
  const LevelLattice* lattice = nullptr;
  bool identity = false;
};

// A slot's word: 0 not made, kSlotMaking while one thread makes it (the others wait on the
// word), else the lattice's address with kSlotReady, and kSlotIdentity where it is intersected
// unblended, in its low bits (lattices are 8-byte aligned). A patch's words are made when a ray
// first reaches it: 8 bytes per level, a patch no ray reaches costs its pointer in slots_ alone.
inline constexpr uintptr_t kSlotMaking = 1, kSlotReady = 2, kSlotIdentity = 4, kSlotBits = 7;
static_assert(alignof(LevelLattice) > kSlotBits);

struct MultiresEngine::PatchSlots {
  std::atomic<uintptr_t> word[kMaxLevels]{};
};

inline MultiresEngine::Slot MultiresEngine::slotOfWord(uintptr_t w) {
  return {reinterpret_cast<const LevelLattice*>(w & ~kSlotBits), (w & kSlotIdentity) != 0};
}

inline uintptr_t MultiresEngine::wordOfSlot(Slot made) {
  return reinterpret_cast<uintptr_t>(made.lattice) | kSlotReady | (made.identity ? kSlotIdentity : 0);
}

inline MultiresEngine::Slot MultiresEngine::readySlot(uint32_t patch, int level) const {
  const PatchSlots* s = slots_[patch].load(std::memory_order_acquire);
  if (!s) return {};
  const uintptr_t w = s->word[level].load(std::memory_order_acquire);
  return (w & kSlotReady) ? slotOfWord(w) : Slot{};
}

inline MultiresEngine::Slot MultiresEngine::slot(uint32_t patch, int level) const {
  const Slot s = readySlot(patch, level);
  return s.lattice ? s : makeOrAwaitSlot(patch, level);
}

// ---------------------------------------------------------------------------------------------
// Geomorphing intersection

struct MultiresEngine::Hit {
  float t = kInfinity;
  float b0 = 0, b1 = 0, b2 = 0;
  const LevelLattice* lattice = nullptr;
  uint16_t cellU = 0, cellV = 0;
  uint8_t triangle = 0;  // 0: (00,10,11); 1: (00,11,01)
  float weight[3] = {1, 1, 1};  // of the triangle's vertices: 1 is the fine vertex
  Vec3f vertex[3];              // the customised triangle that was hit
};


// What a query derives from its ray before its segments: the reciprocal direction, the
// watertight shear, the level of detail and the ray's interval in the scene's box (the kD
// root's). A scalar query makes it from its ray here; a packet makes its lanes' all at once
// (PacketQuery::setUpLanes), lane for lane the same bits, so that the divisions and square
// roots of W rays overlap instead of each ray's chain waiting for the one before.
struct MultiresEngine::RaySetup {
  Vec3f invDir;
  WatertightRay wray;
  RayLod lod;
  bool inScene = false;  // the ray meets the scene's box, within [tMin, tMax]
  float sceneEnter = 0, sceneExit = 0;

  RaySetup() = default;
  RaySetup(const MultiresEngine& e, const Ray& r, const RayDifferential& diff)
      : invDir(reciprocal(r.direction)), wray(r), lod(r, diff, e.scales_) {
    inScene = intersectBox(e.tree_.bounds(), r, invDir, r.tMax, &sceneEnter, &sceneExit);
  }
};

// One ray's query: its level-of-detail segments, their widened windows and its mailbox, set up
// once; then every patch the kD walk meets is tested through testPatch. A scalar walk and a
// packet walk (one query per lane) run the same tests. kAll (the verifier's crossings()):
// every triangle hit in every window is recorded instead of kept as the closest, and the walk
// never narrows, so the records are every candidate the closest-hit query weighs. kCount
// (MultiresSettings::countTraversal): the tests add their work to `counts`.
template <bool kAnyHit, bool kAll, bool kCount>
struct MultiresEngine::Query {
  const MultiresEngine& engine;
  Ray ray;
  Vec3f invDir;
  WatertightRay wray;
  RayLod lod;
  bool geomorph = false;
  int n = 0;  // segments
  LodSegment segs[kMaxLodSegments];
  float lo[kMaxLodSegments], hi[kMaxLodSegments];  // the segments' windows, widened
  int levelOf[kMaxLodSegments];  // segs[k].fine as an array, for the walk's LevelWindows
  // Mailbox: a patch (or grid) referenced by several kD leaves is tested once per ray. Its
  // first test covered the whole ray up to the closest hit of the time (not only the leaf's
  // part) in every segment of the leaf's levels, and the closest hit only shrinks, so a second
  // test cannot find anything new. A patch's key holds the leaf's levels (leaves differ in how
  // many levels their patches serve), a grid's its node and level. Direct mapped: a collision
  // only costs a repeated test.
  static constexpr uint32_t kMailboxSize = 32;
  uint64_t mailbox[kMailboxSize];
  Hit* best;
  std::vector<SurfaceCrossing>* record = nullptr;  // kAll: where the crossings go
  int segment = 0;                                 // kAll: the window being tested
  [[no_unique_address]] TraversalCountsIf<kCount> counts{};  // the thread's record of the ray's type

  // False when the ray cannot hit anything (degenerate, empty interval, empty scene).
  static bool usable(const Ray& r) {
    return isFinite(r.origin) && isFinite(r.direction) && dot(r.direction, r.direction) > 0 && !std::isnan(r.tMin) &&
           !std::isnan(r.tMax) && r.tMax > r.tMin;
  }

  Query(const MultiresEngine& e, const Ray& r, const RayDifferential& diff, int fixedLevel, Hit* hit)
      : Query(e, r, RaySetup(e, r, diff), fixedLevel, hit) {}
  Query(const MultiresEngine& e, const Ray& r, const RaySetup& setup, int fixedLevel, Hit* hit)
      : engine(e), ray(r), invDir(setup.invDir), wray(setup.wray), lod(setup.lod), best(hit) {
    const bool adaptive = fixedLevel < 0 && e.levels_.count > 1;
    geomorph = adaptive && e.settings_.mode == LodMode::Geomorph;
    // Overlap: see MultiresSettings::segmentOverlap. Hits are accepted anywhere within the
    // widened window and the closest one wins, so the overlap cannot add a wrong hit in front
    // of a right one by more than the window's width; it only closes the seam between pairs.
    const float overlap = geomorph ? e.settings_.segmentOverlap : 0.f;
    const int all = setup.inScene ? segmentsInScene(e, setup.sceneEnter, setup.sceneExit, fixedLevel, overlap) : 0;
    auto widening = [&](float t) { return overlap > 0 ? overlap * lod.apexDistance(t) : 0.f; };
    // Segment k ends where k + 1 starts (lodSegments: the same float), so each boundary's
    // widening is computed once and serves both windows.
    const float tMin = ray.tMin, tMax = ray.tMax;
    float widenedStart = 0;  // segment k's t0 widened backwards (k > 0)
    for (int k = 0; k < all; ++k) {
      const LodSegment s = segs[k];
      float a = k > 0 ? widenedStart : s.t0, b = s.t1;
      if (k + 1 < all) {
        const float w = widening(s.t1);
        b = s.t1 + w;
        widenedStart = segs[k + 1].t0 - w;
      }
      a = std::max(a, tMin);
      b = std::min(b, tMax);
      // A segment before tMin is kept only where its window reaches past tMin (segmentsInScene).
      if (!(b > a) && n == 0 && k + 1 < all) continue;
      if (n != k) segs[n] = s;
      lo[n] = a, hi[n] = b, levelOf[n] = s.fine;
      ++n;
    }
    std::fill(mailbox, mailbox + kMailboxSize, ~uint64_t(0));
    best->t = ray.tMax;
  }

  // The ray's segments where they can meet the scene: a camera ray from a pinhole crosses every
  // level between the eye and infinity, but only a few inside the scene's box (the kD root's,
  // outside which nothing can be hit). The span is the box's interval [e0, e1] (RaySetup) widened so that
  // every segment whose window (widened by `overlap`) reaches into it is kept: the same
  // segments there, so the same hits. Returns their count.
  // A ray is the half-line from its origin, and tMin only clips it: a ray from tMin > 0 keeps
  // the segment it starts in and the one before it where that one's window reaches past tMin,
  // so it sees beyond tMin exactly what the whole ray sees (a ray from inside a shape, started
  // in the overlap where the line there is inside the earlier pair's blend, finds its way out
  // through that blend as the line does). Nothing lies before the origin.
  // Rays whose beam has a width at its origin widen by a part of apexDistance, which may grow
  // without bound backwards along the ray (towards the beam's narrowest point): their span
  // reaches back from a start s > 0 by overlap apexDistance(s) / (1 - overlap), not before the
  // origin. Forwards apexDistance grows by at most 1 per unit t, so a segment that starts beyond
  // e1 + overlap apexDistance(e1) / (1 - overlap) has a window beyond e1.
  int segmentsInScene(const MultiresEngine& e, float e0, float e1, int fixedLevel, float overlap) {
    Ray span = ray;
    constexpr float kRounding = 1e-5f;
    const bool pinhole = lod.pinhole;
    const float start = std::max(ray.tMin, e0);  // where the ray can first meet the scene
    if (start > 0 && pinhole) {
      span.tMin = start / (1 + overlap) * (1 - kRounding);
    } else if (ray.tMin > 0 && overlap > 0) {
      const float back = overlap * lod.apexDistance(ray.tMin) / (1 - overlap) * (1 + kRounding);
      span.tMin = std::max(0.f, ray.tMin - (std::isfinite(back) ? back : ray.tMin));
    }
    if (e1 > 0 && overlap < 1) {
      const float reach = pinhole ? e1 / (1 - overlap) : e1 + overlap * lod.apexDistance(e1) / (1 - overlap);
      if (reach >= e1) span.tMax = std::min(ray.tMax, reach * (1 + kRounding));
    }
    return lodSegments(span, lod, e.scales_, fixedLevel, segs);
  }

  // The multi-scale walk's view of the segments (null without a multi-scale tree).
  const LevelWindows* windows() {
    if (!engine.multiScale()) return nullptr;
    levelWindows = {n, levelOf, lo, hi};
    return &levelWindows;
  }
  LevelWindows levelWindows;

  static uint64_t patchKey(uint32_t patch, int lastLevel) { return uint64_t(0x80000000u | uint32_t(lastLevel + 1)) << 32 | patch; }
  static uint64_t gridKey(const Grid& g) { return uint64_t(g.node << 4 | uint32_t(g.level)) << 32 | g.patch; }
  // Whether this is the ray's first test of `key` (and marks it tested).
  bool firstVisit(uint64_t key) {
    uint64_t& seen = mailbox[(uint32_t(key) ^ uint32_t(key >> 32) * 0x9E3779B1u) & (kMailboxSize - 1)];
    if (seen == key) return false;
    seen = key;
    return true;
  }

  // A kD leaf's primitives: patches serving levels up to levels.last, or grids.
  bool testLeaf(const uint32_t* prims, uint32_t count, float tMax, const LeafLevels& levels) {
    bool hitHere = false;
    for (uint32_t i = 0; i < count; ++i) {
      const bool h = levels.grids ? testGrid(engine.grid(prims[i]), tMax) : testPatch(prims[i], tMax, levels.last);
      if (h && kAnyHit) return true;
      hitHere |= h;
      if (!kAnyHit) tMax = std::min(tMax, best->t);
    }
    return hitHere;
  }

  // One patch met by the kD walk in a leaf serving levels up to `lastLevel`: intersected in every
  // such segment whose window overlaps the part of the ray inside the patch's box, each with
  // that segment's level pair. (One walk for all segments: the same (patch, segment) pairs as a
  // walk per segment, front to back.)
  bool testPatch(uint32_t patch, float tMax, int lastLevel) {
    if (!firstVisit(patchKey(patch, lastLevel))) return false;
    return testSegments(engine.hierarchy_->patchBounds(patch), Vec3f(0.f), tMax,
                        [&](int fine) { return fine <= lastLevel; },
                        [&](int fine) { return engine.slot(patch, fine); },
                        [&](int fine) { return engine.readySlot(patch, fine); }, 0);
  }

  // One grid met by the kD walk: its part of the lattice intersected in every segment of the
  // grid's level whose window overlaps the part of the ray inside the grid's box.
  bool testGrid(const Grid& g, float tMax) {
    if (!firstVisit(gridKey(g))) return false;
    const Slot s = engine.slot(g.patch, g.level);
    // The grid's box is in its lattice's frame: tested with the ray moved there, as its triangles.
    return testSegments(s.lattice->nodes[g.node].box, s.lattice->origin, tMax, [&](int fine) { return fine == g.level; },
                        [&](int) { return s; }, [](int) { return Slot{}; }, g.node);
  }

  // The ray moved into the frame at `frame` (a lattice's origin): only the origin changes, by one
  // subtraction per coordinate, the same for every lattice of a scene node (they share the
  // origin), so the node's triangles all meet the same line and stay watertight. Exact (Sterbenz)
  // where the ray starts within a factor 2 of the frame's coordinates, and x - 0 = x: rays keep
  // their bits in world-space lattices.
  static Vec3f originIn(Vec3f rayOrigin, Vec3f frame) { return rayOrigin - frame; }

  // The segments of the levels `serves` accepts whose windows overlap the ray's part in `box`
  // (given in the frame at `frame`), each against the lattice `slotOf(level)` (its BVH's subtree
  // at `start`).
  // `readyOf(level)`: the slot if it is made already, else one without a lattice (segments sharing a lattice are
  // merged only where both slots are made, so merging never makes a lattice).
  template <typename Serves, typename SlotOf, typename ReadyOf>
  bool testSegments(const Bounds3f& box, Vec3f frame, float tMax, Serves&& serves, SlotOf&& slotOf, ReadyOf&& readyOf,
                    uint32_t start) {
    float e0, e1;
    Ray inFrame = ray;
    inFrame.origin = originIn(ray.origin, frame);
    if constexpr (kCount) counts->boxesTested.add(1);
    if (!intersectBox(box, inFrame, invDir, tMax, &e0, &e1)) return false;
    if constexpr (kCount) counts->boxesPassed.add(1);
    bool hitHere = false;
    for (int k = 0; k < n; ++k) {
      if (hi[k] < e0 || !serves(segs[k].fine)) continue;
      if (lo[k] > e1) break;
      const float limit = kAnyHit ? tMax : best->t;
      Ray window = ray;
      window.tMin = lo[k];
      window.tMax = std::min(hi[k], limit);
      if (!(window.tMax > window.tMin)) continue;
      const Slot s = slotOf(segs[k].fine);
      const int first = k;
      if constexpr (!kAll) {
        k = lastSharing(k, e1, s, serves, readyOf);
        window.tMax = std::min(hi[k], limit);
      }
      segment = k;
      if constexpr (kCount) counts->windows.add(1);
      if (testLattice(s, window, segs[first].fine - 1, start)) {
        if (kAnyHit) return true;
        hitHere = true;
      }
    }
    return hitHere;
  }

  // Whether two slots show a ray the same surface: one lattice, unblended in both (a level
  // whose rates equal the coarser level's shares its lattice, and level 0 is its own).
  bool sameSurface(const Slot& a, const Slot& b) const {
    return a.lattice == b.lattice && (!geomorph || (a.identity && b.identity));
  }
  // The last segment from k on that shows the ray segment k's surface (`s`, sameSurface), in an
  // unbroken run of served segments whose windows start within the box's exit e1 and whose slots
  // are made (`readyOf`): their windows are one interval (each overlaps the next), so one lattice
  // test over their union finds what a test per window would (the same triangles and bits; the
  // closest of the union is the closest of the closest per window). Shared coarse lattices are
  // what a wide beam (shadow, AO and reflection rays away from their origin) crosses level after
  // level: a small patch is one cell at many levels.
  template <typename Serves, typename ReadyOf>
  int lastSharing(int k, float e1, const Slot& s, Serves&& serves, ReadyOf&& readyOf) const {
    for (; k + 1 < n && !(lo[k + 1] > e1) && serves(segs[k + 1].fine); ++k) {
      const Slot next = readyOf(segs[k + 1].fine);
      if (!next.lattice || !sameSurface(s, next)) break;
    }
    return k;
  }

  // One lattice (its BVH's subtree at `start`) within one window, with the segment's pair
  // (intersect/geomorph.h).
  [[gnu::always_inline]] bool testLattice(const Slot& s, const Ray& window, int coarseLevel, uint32_t start = 0) {
    const LevelLattice& L = *s.lattice;
    LatticeBlend blend;
    blend.on = geomorph && !s.identity;  // level 0 (coarseLevel -1) is always identity
    blend.lod = &lod;
    blend.invCoarseScale2 = blend.on ? 1 / engine.scales_.scale2[coarseLevel] : 0.f;
    return intersectGeomorphLattice<kCount>(L, start, window, invDir, wray, blend, [&](const LatticeCrossing& x) {
      if constexpr (kAll) {
        recordCrossing(L, window.origin - L.origin, x);
        return CrossingUse::Recorded;
      }
      if (kAnyHit) return CrossingUse::Stop;
      best->t = x.hit.t;
      best->b0 = x.hit.b0; best->b1 = x.hit.b1; best->b2 = x.hit.b2;
      best->lattice = &L;
      best->cellU = uint16_t(x.cellU);
      best->cellV = uint16_t(x.cellV);
      best->triangle = uint8_t(x.triangle);
      for (int a = 0; a < 3; ++a) {
        best->weight[a] = x.weight[a];
        best->vertex[a] = x.vertex[a];
      }
      return CrossingUse::Closest;
    }, counts);
  }

  void recordCrossing(const LevelLattice& L, Vec3f localOrigin, const LatticeCrossing& c) {
    SurfaceCrossing x;
    const Vec3f a = c.vertex[0], b = c.vertex[1], d = c.vertex[2];
    x.t = c.hit.t;
    x.normal = cross(b - a, d - a);
    x.surface = uint64_t(reinterpret_cast<uintptr_t>(&L));
    x.element = uint32_t(c.cellV * L.row() + c.cellU) * 2 + uint32_t(c.triangle);
    x.level = segs[segment].fine;
    x.segment = segment;
    x.segmentT0 = segs[segment].t0;
    x.segmentT1 = segs[segment].t1;
    x.windowLo = lo[segment];
    x.windowHi = hi[segment];
    // World space for the verifier (the normal above is the frame's: more precise, same winding).
    x.hasVertices = true;
    x.vertex[0] = a + L.origin, x.vertex[1] = b + L.origin, x.vertex[2] = d + L.origin;
    x.coordinateScale = maxComponent(max(max(abs(localOrigin), abs(a)), max(abs(b), abs(d))));
    record->push_back(x);
  }
};

// ---------------------------------------------------------------------------------------------
// One ray's walk (multires_engine.cpp traces without counting, multires_counting.cpp with)

template <bool kAnyHit, bool kCount>
bool MultiresEngine::trace(const Ray& ray, const RayDifferential& diff, int fixedLevel, Hit* best) const {
  using Q = Query<kAnyHit, false, kCount>;
  TraversalCountsIf<kCount> counts{};
  if constexpr (kCount) {
    counts = &countsForThisThread();
    ++counts->rays;
  }
  if (!Q::usable(ray) || tree_.empty()) return false;
  Q q(*this, ray, diff, fixedLevel, best);
  q.counts = counts;
  const LazyKdTree& tree = treeForThisThread();
  bool found = false;
  float limit = ray.tMax;
  auto visitLeaf = [&](const uint32_t* prims, uint32_t count, float* lim, const LeafLevels& levels) {
    if (!q.testLeaf(prims, count, *lim, levels)) return;
    found = true;
    *lim = kAnyHit ? -kInfinity : best->t;  // any hit: the walk ends
  };
  if constexpr (kCount) tree.walk(ray, q.invDir, &limit, q.windows(), visitLeaf, counts);
  else tree.walk(ray, q.invDir, &limit, q.windows(), visitLeaf);
  return found;
}

}  // namespace razor
