// MultiresEngine's per-ray machinery, shared by its scalar traversal (multires_engine.cpp) and
// its packets (multires_packets.cpp): a patch's lazy slot, the ray's continuous level (RayLod),
// the closest hit's record and the per-ray query that tests the patches a kD walk meets.
// Internal to the engine: nothing outside razor/accel includes it.
#pragma once

#include <algorithm>
#include <atomic>
#include <cmath>

#include "razor/accel/multires_engine.h"

namespace razor {

// One patch at one level, made once by the first thread that needs it; the others wait.
struct MultiresEngine::Slot {
  std::atomic<uint8_t> state{0};  // 0: not made, 1: being made, 2: ready
  bool identity = false;          // intersect the vertices themselves (no coarser level)
  const LevelLattice* lattice = nullptr;
};

// lambda(t) = log2(E_0 / m) - log2(s(t)), with s(t) as RayScale computes it: the smaller of the
// two differential widths perpendicular to the ray, never below the origin's scale. Each width
// is |a + b t| for the perpendicular parts a, b of the differential's origin and direction.
struct MultiresEngine::RayLod {
  Vec3f origin, direction;
  float invDirectionLength2;
  Vec3f ax, bx, ay, by;
  float originScale2;
  float logE0m;
  float maxLevel;

  // `logE0m`: log2(E_0 / m), the engine's per frame (one logarithm per frame, not per ray).
  RayLod(const Ray& ray, const RayDifferential& d, float logE0m, const LevelSet& levels)
      : origin(ray.origin), direction(ray.direction) {
    invDirectionLength2 = 1 / dot(ray.direction, ray.direction);
    const Vec3f u = normalize(ray.direction);
    auto perp = [&](Vec3f v) { return v - u * dot(v, u); };
    ax = perp(d.dOriginX); bx = perp(d.dDirectionX);
    ay = perp(d.dOriginY); by = perp(d.dDirectionY);
    originScale2 = d.originScale * d.originScale;
    this->logE0m = logE0m;
    maxLevel = float(levels.count - 1);
  }
  float scale2(float t) const {
    const Vec3f x = ax + bx * t, y = ay + by * t;
    float w2 = std::min(dot(x, x), dot(y, y));
    if (std::isnan(w2)) w2 = originScale2;
    return std::max(w2, originScale2);
  }
  float lambda(float t) const {
    const float l = logE0m - 0.5f * std::log2(scale2(t));
    if (std::isnan(l)) return maxLevel;  // no usable scale: full detail
    return std::clamp(l, 0.f, maxLevel);
  }
  // The geomorph weight clamp(lambda(t) - c, 0, 1) of the pair (c, c + 1), given the inverse
  // square of the coarse level's scale; the logarithm only where it is strictly inside (0, 1).
  // lambda - c = -log2(s / coarseScale) = -0.5 log2(s2 / coarseScale2): the ratio form makes
  // the ends exact (w = 0 at the ratio 1, w = 1 at 1/4), so the fast logarithm keeps the weight
  // continuous where the pair starts and ends.
  float weight(float t, float invCoarseScale2) const {
    const float r = scale2(t) * invCoarseScale2;
    if (r >= 1) return 0;         // lambda <= c
    if (r <= 0.25f) return 1;     // lambda >= c + 1
    const float w = -0.5f * fastLog2(r);
    return std::isnan(w) ? 1.f : std::clamp(w, 0.f, 1.f);
  }
  // How far along the ray the beam's scale changes by its own size, s / |ds/dt| at t: the
  // distance from t back to the beam's apex (t itself for a pinhole). The windows widen by a
  // fixed part of it, so a level boundary gets the same overlap in level terms on every ray: a
  // secondary ray whose beam is already wide at its origin changes level as slowly as the camera
  // ray through the same beam, and gets the same overlap (widened by a part of t alone, its
  // windows near the origin shrank to nothing and a ray crossing there could slip between two
  // pairs' blends).
  float apexDistance(float t) const {
    if (ax == Vec3f(0.f) && ay == Vec3f(0.f)) return std::abs(t);
    const Vec3f x = ax + bx * t, y = ay + by * t;
    const float wx = dot(x, x), wy = dot(y, y);
    const float slope = wx <= wy ? std::abs(dot(x, bx)) : std::abs(dot(y, by));  // |w| d|w|/dt of the narrower
    const float a = std::min(wx, wy) / slope;
    return a >= 0 ? a : kInfinity;  // a stationary width (slope 0) or NaN: no bound
  }
  // Where point p projects onto the ray (never behind the origin).
  float project(Vec3f p) const { return project(p, origin); }
  // The same in a lattice's frame: p and the ray's origin both relative to the lattice's origin.
  float project(Vec3f p, Vec3f rayOrigin) const {
    return std::max(0.f, dot(p - rayOrigin, direction) * invDirectionLength2);
  }
};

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

namespace {

// The customised vertex: P + w (V - P). Exactly V at w = 1 and exactly P at w = 0, and a pure
// function of (V, P, w), so every triangle that shares V moves it to the same bits.
inline Vec3f blendVertex(Vec3f v, Vec3f p, float w) {
  if (w >= 1 || v == p) return v;
  if (w <= 0) return p;
  return p + (v - p) * w;
}

}  // namespace

// One ray's query: its level-of-detail segments, their widened windows and its mailbox, set up
// once; then every patch the kD walk meets is tested through testPatch. A scalar walk and a
// packet walk (one query per lane) run the same tests. kAll (the verifier's crossings()):
// every triangle hit in every window is recorded instead of kept as the closest, and the walk
// never narrows, so the records are every candidate the closest-hit query weighs.
template <bool kAnyHit, bool kAll>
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

  // False when the ray cannot hit anything (degenerate, empty interval, empty scene).
  static bool usable(const Ray& r) {
    return isFinite(r.origin) && isFinite(r.direction) && dot(r.direction, r.direction) > 0 && !std::isnan(r.tMin) &&
           !std::isnan(r.tMax) && r.tMax > r.tMin;
  }

  Query(const MultiresEngine& e, const Ray& r, const RayDifferential& diff, int fixedLevel, Hit* hit)
      : engine(e), ray(r), invDir(reciprocal(r.direction)), wray(r),
        lod(r, diff, e.logE0m_, e.levels_), best(hit) {
    const bool adaptive = fixedLevel < 0 && e.levels_.count > 1;
    geomorph = adaptive && e.settings_.mode == LodMode::Geomorph;
    // Overlap: see MultiresSettings::segmentOverlap. Hits are accepted anywhere within the
    // widened window and the closest one wins, so the overlap cannot add a wrong hit in front
    // of a right one by more than the window's width; it only closes the seam between pairs.
    const float overlap = geomorph ? e.settings_.segmentOverlap : 0.f;
    n = segmentsInScene(e, fixedLevel, overlap);
    auto widening = [&](float t) { return overlap > 0 ? overlap * lod.apexDistance(t) : 0.f; };
    for (int k = 0; k < n; ++k) {
      lo[k] = k > 0 ? segs[k].t0 - widening(segs[k].t0) : segs[k].t0;
      hi[k] = k + 1 < n ? segs[k].t1 + widening(segs[k].t1) : segs[k].t1;
      lo[k] = std::max(lo[k], ray.tMin);
      hi[k] = std::min(hi[k], ray.tMax);
      levelOf[k] = segs[k].fine;
    }
    std::fill(mailbox, mailbox + kMailboxSize, ~uint64_t(0));
    best->t = ray.tMax;
  }

  // The ray's segments where they can meet the scene: a camera ray from a pinhole crosses every
  // level between the eye and infinity, but only a few inside the scene's box (the kD root's,
  // outside which nothing can be hit). The span is the box's interval [e0, e1] widened so that
  // every segment whose window (widened by `overlap`) reaches into it is kept: the same
  // segments there, so the same hits. Returns their count.
  // Rays whose beam has a width at its origin widen by a part of apexDistance, which may grow
  // without bound backwards along the ray (towards the beam's narrowest point): their span keeps
  // the ray's own start. Forwards apexDistance grows by at most 1 per unit t, so a segment that
  // starts beyond e1 + overlap apexDistance(e1) / (1 - overlap) has a window beyond e1.
  int segmentsInScene(const MultiresEngine& e, int fixedLevel, float overlap) {
    Ray span = ray;
    float e0, e1;
    if (!intersectBox(e.tree_.bounds(), ray, invDir, ray.tMax, &e0, &e1)) return 0;
    constexpr float kRounding = 1e-5f;
    const bool pinhole = lod.ax == Vec3f(0.f) && lod.ay == Vec3f(0.f);
    if (e0 > 0 && pinhole) span.tMin = std::max(ray.tMin, e0 / (1 + overlap) * (1 - kRounding));
    if (e1 > 0 && overlap < 1) {
      const float reach = pinhole ? e1 / (1 - overlap) : e1 + overlap * lod.apexDistance(e1) / (1 - overlap);
      if (reach >= e1) span.tMax = std::min(ray.tMax, reach * (1 + kRounding));
    }
    return e.segmentsFor(span, lod, fixedLevel, segs);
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
                        [&](int fine) -> const Slot& { return engine.slot(patch, fine); }, 0);
  }

  // One grid met by the kD walk: its part of the lattice intersected in every segment of the
  // grid's level whose window overlaps the part of the ray inside the grid's box.
  bool testGrid(const Grid& g, float tMax) {
    if (!firstVisit(gridKey(g))) return false;
    const Slot& s = engine.slot(g.patch, g.level);
    // The grid's box is in its lattice's frame: tested with the ray moved there, as its triangles.
    return testSegments(s.lattice->nodes[g.node].box, s.lattice->origin, tMax, [&](int fine) { return fine == g.level; },
                        [&](int) -> const Slot& { return s; }, g.node);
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
  template <typename Serves, typename SlotOf>
  bool testSegments(const Bounds3f& box, Vec3f frame, float tMax, Serves&& serves, SlotOf&& slotOf, uint32_t start) {
    float e0, e1;
    Ray inFrame = ray;
    inFrame.origin = originIn(ray.origin, frame);
    if (!intersectBox(box, inFrame, invDir, tMax, &e0, &e1)) return false;
    bool hitHere = false;
    for (int k = 0; k < n; ++k) {
      if (hi[k] < e0 || !serves(segs[k].fine)) continue;
      if (lo[k] > e1) break;
      Ray window = ray;
      window.tMin = lo[k];
      window.tMax = std::min(hi[k], kAnyHit ? tMax : best->t);
      if (!(window.tMax > window.tMin)) continue;
      segment = k;
      if (testLattice(slotOf(segs[k].fine), window, segs[k].fine - 1, start)) {
        if (kAnyHit) return true;
        hitHere = true;
      }
    }
    return hitHere;
  }

  // One lattice (its BVH's subtree at `start`) within one window: front to back, each leaf's
  // customised vertices made once. Inlined into both callers (the innermost loop; called out of
  // line it cost 10-15% of the rays/s).
  [[gnu::always_inline]] bool testLattice(const Slot& s, const Ray& window, int coarseLevel, uint32_t start = 0) {
    const LevelLattice& L = *s.lattice;
    const bool blend = geomorph && !s.identity;  // level 0 (coarseLevel -1) is always identity
    const float invCoarseScale2 = blend ? 1 / engine.levelScale2_[coarseLevel] : 0.f;
    const int row = L.row();
    float limit = window.tMax;
    bool hitHere = false;
    // The ray in the lattice's frame: boxes, blend projections and triangles all see this origin.
    const Vec3f localOrigin = originIn(window.origin, L.origin);
    Ray local = window;
    local.origin = localOrigin;
    WatertightRay lray = wray;  // the shear depends on the direction alone
    lray.origin = localOrigin;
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
          if (!blend) {
            v[dst] = fineV;
            w[dst] = 1;
            continue;
          }
          w[dst] = lod.weight(lod.project(fineV, localOrigin), invCoarseScale2);
          v[dst] = blendVertex(fineV, L.coarsePosition[src], w[dst]);
        }
      for (int cv = node.v0; cv < node.v1; ++cv)
        for (int cu = node.u0; cu < node.u1; ++cu) {
          const int i00 = (cv - node.v0) * du + (cu - node.u0);
          const int corner[2][3] = {{i00, i00 + 1, i00 + du + 1}, {i00, i00 + du + 1, i00 + du}};
          for (int tri = 0; tri < 2; ++tri) {
            const int* c = corner[tri];
            TriangleHit th;
            if (!intersectTriangle(lray, v[c[0]], v[c[1]], v[c[2]], window.tMin, limit, &th)) continue;
            if constexpr (kAll) {
              recordCrossing(L, localOrigin, th.t, uint32_t(cv * row + cu) * 2 + uint32_t(tri), v[c[0]], v[c[1]],
                             v[c[2]]);
              continue;
            }
            hitHere = true;
            if (kAnyHit) return true;
            limit = th.t;
            best->t = th.t;
            best->b0 = th.b0; best->b1 = th.b1; best->b2 = th.b2;
            best->lattice = &L;
            best->cellU = uint16_t(cu);
            best->cellV = uint16_t(cv);
            best->triangle = uint8_t(tri);
            for (int a = 0; a < 3; ++a) {
              best->weight[a] = w[c[a]];
              best->vertex[a] = v[c[a]];
            }
          }
        }
    }
    return hitHere;
  }

  void recordCrossing(const LevelLattice& L, Vec3f localOrigin, float t, uint32_t element, Vec3f a, Vec3f b, Vec3f c) {
    SurfaceCrossing x;
    x.t = t;
    x.normal = cross(b - a, c - a);
    x.surface = uint64_t(reinterpret_cast<uintptr_t>(&L));
    x.element = element;
    x.level = segs[segment].fine;
    x.segment = segment;
    x.segmentT0 = segs[segment].t0;
    x.segmentT1 = segs[segment].t1;
    x.windowLo = lo[segment];
    x.windowHi = hi[segment];
    // World space for the verifier (the normal above is the frame's: more precise, same winding).
    x.hasVertices = true;
    x.vertex[0] = a + L.origin, x.vertex[1] = b + L.origin, x.vertex[2] = c + L.origin;
    x.coordinateScale = maxComponent(max(max(abs(localOrigin), abs(a)), max(abs(b), abs(c))));
    record->push_back(x);
  }
};

}  // namespace razor
