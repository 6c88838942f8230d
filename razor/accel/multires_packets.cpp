// SIMD ray packets through MultiresEngine (issue 4 item 5): W rays walk the frame's kD-tree
// together (LazyKdTree::walkPacket), and each patch a leaf holds is tested against all the
// lanes that reach it at once: the patch's box, its lattice BVH, the blend weights of each
// vertex and the geomorphed triangles, W lanes per instruction. Per lane everything is what the
// scalar query (multires_query.h) does for that ray: its segments and their widened windows,
// its mailbox, its own weights (a geomorphed triangle differs from ray to ray). The kernels
// mirror the scalar code operation for operation, so each lane computes the scalar trace's
// bits; only the order in which a packet visits lattice nodes follows the majority of its
// lanes, which matters only for two triangles at exactly the same distance.
#include <bit>
#include <new>

#include "razor/accel/multires_engine.h"
#include "razor/accel/multires_query.h"
#include "razor/core/lanes.h"
#include "razor/intersect/triangle_packet.h"

namespace razor {

template <int W, bool kAnyHit>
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
  Hit hit[W];
  Mask blocked = 0;  // any hit: lanes found blocked
  bool geomorph = false;
  // Lane-wise copies of what the kernels read beyond the packet's rays: their shear (triangle
  // test; its origins are set per lattice, in the lattice's frame) and their RayLod (blend
  // weights).
  WatertightRays<W> wray;
  F invDirectionLength2{}, ax[3]{}, bx[3]{}, ay[3]{}, by[3]{}, originScale2{};

  // Lanes for rays[first, first + count) (count <= W), the unusable rays left out.
  PacketQuery(const MultiresEngine& e, const Ray* rays, const RayDifferential* diffs, int first, int count)
      : engine(e) {
    for (int k = 0; k < count; ++k) {
      const Ray& r = rays[first + k];
      if (!Q::usable(r) || e.tree_.empty()) continue;
      const int i = packet.count++;
      ray[i] = first + k;
      query[i] = new (storage[i]) Q(e, r, diffs[first + k], e.settings_.fixedLevel, &hit[i]);
      const Q& q = *query[i];
      geomorph = q.geomorph;  // the same for every lane: the frame's mode
      for (int a = 0; a < 3; ++a) {
        packet.origin[a][i] = r.origin[a];
        packet.inverse[a][i] = q.invDir[a];
        packet.direction[a][i] = r.direction[a];
        ax[a][i] = q.lod.ax[a], bx[a][i] = q.lod.bx[a], ay[a][i] = q.lod.ay[a], by[a][i] = q.lod.by[a];
      }
      packet.tMin[i] = r.tMin;
      packet.tMax[i] = packet.limit[i] = r.tMax;
      packet.windows[i] = query[i]->windows();
      wray.set(i, q.wray);
      invDirectionLength2[i] = q.lod.invDirectionLength2;
      originScale2[i] = q.lod.originScale2;
    }
  }

  F limit() const { return L::load(packet.limit); }

  // The lanes' origins moved into the frame at `frame` (Query::originIn, lane-wise).
  void originsIn(Vec3f frame, F* out) const {
    for (int a = 0; a < 3; ++a) out[a] = L::load(packet.origin[a]) - frame[a];
  }

  // intersectBox (grid.h) for every lane in `m` within [t0, t1], the box and the lanes' origins
  // `o` in one frame: the lanes that meet the box, with their entry and exit distances.
  Mask boxTest(const Bounds3f& b, const F* o, F t0, F t1, Mask m, F* enter, F* exit) const {
    for (int a = 0; a < 3; ++a) {
      const F origin = o[a], inverse = L::load(packet.inverse[a]);
      const F tLower = (b.lower[a] - origin) * inverse;
      const F tUpper = (b.upper[a] - origin) * inverse;
      const I positive = inverse >= 0.f;
      const F tNear = L::select(positive, tLower, tUpper);
      const F tFar = L::select(positive, tUpper, tLower) * (1 + 2 * gamma(3));
      t0 = L::select(tNear > t0, tNear, t0);
      t1 = L::select(tFar < t1, tFar, t1);
    }
    *enter = t0;
    *exit = t1;
    return m & L::mask(t0 <= t1);
  }

  // RayLod::project (in a lattice's frame: `o` the lanes' origins there) and RayLod::weight,
  // lane-wise.
  F project(Vec3f p, const F* o) const {
    F dir[3];
    for (int a = 0; a < 3; ++a) dir[a] = L::load(packet.direction[a]);
    const F d = (p.x - o[0]) * dir[0] + (p.y - o[1]) * dir[1] + (p.z - o[2]) * dir[2];
    return L::max(L::splat(0.f), d * invDirectionLength2);
  }
  F weight(F t, float invCoarseScale2) const {
    F x[3], y[3];
    for (int a = 0; a < 3; ++a) {
      x[a] = ax[a] + bx[a] * t;
      y[a] = ay[a] + by[a] * t;
    }
    F w2 = L::min(x[0] * x[0] + x[1] * x[1] + x[2] * x[2], y[0] * y[0] + y[1] * y[1] + y[2] * y[2]);
    w2 = L::select(w2 != w2, originScale2, w2);
    const F r = L::max(w2, originScale2) * invCoarseScale2;
    // The logarithm's lanes are used only where r lies in (0.25, 1): positive, normal.
    F w = -0.5f * L::fastLog2(r);
    w = L::select(w < 0.f, L::splat(0.f), L::select(1.f < w, L::splat(1.f), w));
    w = L::select(r <= 0.25f, L::splat(1.f), w);
    w = L::select(r >= 1.f, L::splat(0.f), w);
    return L::select(r != r, L::splat(1.f), w);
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
                 [&](int fine) -> const Slot& { return engine.slot(patch, fine); }, 0);
  }

  // Query::testGrid for the lanes in `m`.
  void testGrid(const Grid& g, Mask m) {
    m = firstVisits(Q::gridKey(g), m);
    if (!m) return;
    const Slot& s = engine.slot(g.patch, g.level);
    testSegments(s.lattice->nodes[g.node].box, s.lattice->origin, m, [&](int fine) { return fine == g.level; },
                 [&](int) -> const Slot& { return s; }, g.node);
  }

  // For the lanes in `m`: each lane's segments of the levels `serves` accepts whose windows
  // overlap its part of `box`, in order, each against the lattice `slotOf(level)` (its BVH's
  // subtree at `start`); lanes whose next segment has the same level are tested together.
  template <typename Serves, typename SlotOf>
  void testSegments(const Bounds3f& box, Vec3f frame, Mask m, Serves&& serves, SlotOf&& slotOf, uint32_t start) {
    F enter, exit, o[3];
    originsIn(frame, o);
    const Mask live = boxTest(box, o, L::load(packet.tMin), kAnyHit ? L::load(packet.tMax) : limit(), m, &enter, &exit);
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
      for (Mask k = pending; k; k &= k - 1) {
        const int i = std::countr_zero(k);
        const Q& q = *query[i];
        const int s = next[i];
        if (q.segs[s].fine != fine) continue;
        group |= Mask(1) << i;
        lo[i] = q.lo[s];
        hi[i] = std::min(q.hi[s], kAnyHit ? q.ray.tMax : packet.limit[i]);
        if (!advance(i, s + 1)) pending &= ~(Mask(1) << i);
      }
      group &= L::mask(L::load(hi) > L::load(lo));
      if (group) testLattice(slotOf(fine), L::load(lo), L::load(hi), group, fine - 1, start);
      pending &= ~blocked;
    }
  }

  // Query::testLattice for the lanes in `m`, each within its window [lo, hi] (inlined as the
  // scalar one).
  [[gnu::always_inline]] void testLattice(const Slot& s, F lo, F hi, Mask m, int coarseLevel, uint32_t start) {
    const LevelLattice& lattice = *s.lattice;
    const bool blend = geomorph && !s.identity;
    const float invCoarseScale2 = blend ? 1 / engine.levelScale2_[coarseLevel] : 0.f;
    const int row = lattice.row();
    F closest = hi;  // per lane: the window's end, then the closest hit in it
    // The lanes in the lattice's frame (Query::testLattice): boxes, projections, triangles.
    F o[3];
    originsIn(lattice.origin, o);
    for (int a = 0; a < 3; ++a) wray.origin[a] = o[a];
    F enter, exit;
    m = boxTest(lattice.nodes[start].box, o, lo, closest, m, &enter, &exit);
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
      Mask active = entry.mask & ~blocked & ~L::mask(entry.tEnter > closest);
      if (!active) continue;
      const LatticeNode& node = lattice.nodes[entry.node];
      if (node.right >= 0) {
        const int left = entry.node + 1, right = node.right;
        F l0, l1, r0, r1;
        const Mask hitLeft = boxTest(lattice.nodes[left].box, o, lo, closest, active, &l0, &l1);
        const Mask hitRight = boxTest(lattice.nodes[right].box, o, lo, closest, active, &r0, &r1);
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
          w[dst] = weight(project(fine, o), invCoarseScale2);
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
            F t{}, b0{}, b1{}, b2{};
            const Mask hits = intersectTriangles<W>(wray, v[c[0]], v[c[1]], v[c[2]], sheared[c[0]], sheared[c[1]],
                                                    sheared[c[2]], lo, closest, active, &t, &b0, &b1, &b2);
            if (!hits) continue;
            if (kAnyHit) {
              blocked |= hits;
              active &= ~hits;
              for (Mask k = hits; k; k &= k - 1) packet.limit[std::countr_zero(k)] = -kInfinity;
              continue;
            }
            closest = L::select(L::fromMask(hits), t, closest);
            for (Mask k = hits; k; k &= k - 1) {
              const int i = std::countr_zero(k);
              Hit& h = hit[i];
              h.t = packet.limit[i] = t[i];
              h.b0 = b0[i], h.b1 = b1[i], h.b2 = b2[i];
              h.lattice = &lattice;
              h.cellU = uint16_t(cu);
              h.cellV = uint16_t(cv);
              h.triangle = uint8_t(tri);
              for (int a = 0; a < 3; ++a) {
                h.weight[a] = w[c[a]][i];
                h.vertex[a] = Vec3f(v[c[a]][0][i], v[c[a]][1][i], v[c[a]][2][i]);
              }
            }
          }
        }
    }
  }
};

template <int W, bool kAnyHit>
void MultiresEngine::tracePackets(const Ray* rays, const RayDifferential* diffs, int count, bool* result,
                                  SurfaceHit* hits) const {
  using P = PacketQuery<W, kAnyHit>;
  LazyKdTree::PacketCounters& counters = threads_.local().packets;
  const LazyKdTree& tree = treeForThisThread();
  for (int first = 0; first < count; first += W) {
    const int n = std::min(W, count - first);
    for (int k = 0; k < n; ++k) result[first + k] = false;
    P p(*this, rays, diffs, first, n);
    if (p.packet.count == 0) continue;
    tree.walkPacket<W>(p.packet, [&](const uint32_t* prims, uint32_t primCount, uint32_t mask, const LeafLevels& levels) {
      for (uint32_t k = 0; k < primCount && (mask & ~p.blocked); ++k) {
        if (levels.grids) p.testGrid(grid(prims[k]), mask & ~p.blocked);
        else p.testPatch(prims[k], mask & ~p.blocked, levels.last);
      }
    }, &counters);
    for (int i = 0; i < p.packet.count; ++i) {
      const int r = p.ray[i];
      if (kAnyHit) {
        result[r] = (p.blocked >> i) & 1;
      } else if (p.hit[i].lattice) {
        result[r] = true;
        hits[r] = surfaceHit(rays[r], p.hit[i]);
      }
    }
  }
}

void MultiresEngine::occludedPacket(const Ray* rays, const RayDifferential* diffs, int count, bool* blocked) const {
  switch (settings_.packetWidth) {
    case 4: return tracePackets<4, true>(rays, diffs, count, blocked, nullptr);
    case 8: return tracePackets<8, true>(rays, diffs, count, blocked, nullptr);
    case 16: return tracePackets<16, true>(rays, diffs, count, blocked, nullptr);
    default: Accelerator::occludedPacket(rays, diffs, count, blocked);
  }
}

void MultiresEngine::intersectPacket(const Ray* rays, const RayDifferential* diffs, int count, SurfaceHit* hits,
                                     bool* found) const {
  switch (settings_.packetWidth) {
    case 4: return tracePackets<4, false>(rays, diffs, count, found, hits);
    case 8: return tracePackets<8, false>(rays, diffs, count, found, hits);
    case 16: return tracePackets<16, false>(rays, diffs, count, found, hits);
    default: Accelerator::intersectPacket(rays, diffs, count, hits, found);
  }
}

}  // namespace razor
