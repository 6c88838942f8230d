// The watertight ray/triangle test (triangle.h) for W rays at once, each lane with its own
// triangle (a geomorphed triangle differs per ray). Written step for step like the scalar test,
// so every lane computes the same bits; the rare lanes whose edge function is exactly zero in
// single precision (the double-precision recomputation and the tie-break) are handed to the
// scalar test, which decides them exactly as it would alone.
#pragma once

#include "razor/core/lanes.h"
#include "razor/intersect/triangle.h"

namespace razor {

// The per-ray part of the test for W rays: each lane's axis permutation and shear, and origin
// (which a caller may replace, e.g. by the origin in a lattice's frame: `lane[i].origin` is then
// stale, and the scalar fallback takes the origin from `origin`).
template <int W>
struct WatertightRays {
  using L = Lanes<W>;
  // Lane i is set by set(i, ...); lanes never set, by clearUnusedLanes (vector steps read all W).
  typename L::F origin[3];
  typename L::I kxIs0, kxIs1, kyIs0, kyIs1, kzIs0, kzIs1;
  typename L::F sx, sy, sz;
  WatertightRay lane[W];  // for the lanes the scalar test decides
  // Whether every lane set has the same permutation (kx, ky, kz): a coherent packet's usual case,
  // where shear() indexes the axes instead of selecting them lane by lane.
  bool uniform = true;
  int kx = -1, ky = -1, kz = -1;

  void set(int i, const WatertightRay& r) {
    if (kx < 0) kx = r.kx, ky = r.ky, kz = r.kz;
    uniform = uniform && r.kx == kx && r.ky == ky && r.kz == kz;
    lane[i] = r;
    for (int a = 0; a < 3; ++a) origin[a][i] = r.origin[a];
    kxIs0[i] = r.kx == 0 ? -1 : 0, kxIs1[i] = r.kx == 1 ? -1 : 0;
    kyIs0[i] = r.ky == 0 ? -1 : 0, kyIs1[i] = r.ky == 1 ? -1 : 0;
    kzIs0[i] = r.kz == 0 ? -1 : 0, kzIs1[i] = r.kz == 1 ? -1 : 0;
    sx[i] = r.sx, sy[i] = r.sy, sz[i] = r.sz;
  }
  // Lanes [0, count) from their rays' origins and directions at once: WatertightRay's
  // permutation and shear as vector steps (the same comparisons and divisions, so lane for lane
  // the bits set(i, WatertightRay(ray)) gives), the other lanes cleared.
  void set(const typename L::F o[3], const typename L::F d[3], int count) {
    using F = typename L::F;
    using I = typename L::I;
    const F ad[3] = {L::abs(d[0]), L::abs(d[1]), L::abs(d[2])};
    // maxDimension: (x > y) ? (x > z ? 0 : 2) : (y > z ? 1 : 2).
    const I xOverY = ad[0] > ad[1];
    const I z0 = xOverY & (ad[0] > ad[2]), z1 = ~xOverY & (ad[1] > ad[2]), z2 = ~(z0 | z1);
    const F dz = L::select(z0, d[0], L::select(z1, d[1], d[2]));
    // kx = (kz + 1) % 3 and ky = (kx + 1) % 3, swapped where the direction along kz is negative.
    const I flip = dz < 0.f;
    kzIs0 = z0, kzIs1 = z1;
    kxIs0 = L::select(flip, z1, z2), kxIs1 = L::select(flip, z2, z0);
    kyIs0 = L::select(flip, z2, z1), kyIs1 = L::select(flip, z0, z2);
    const F dx = L::select(kxIs0, d[0], L::select(kxIs1, d[1], d[2]));
    const F dy = L::select(kyIs0, d[0], L::select(kyIs1, d[1], d[2]));
    sx = dx / dz, sy = dy / dz, sz = 1.f / dz;
    for (int a = 0; a < 3; ++a) origin[a] = o[a];
    auto axis = [](int lane, I is0, I is1) { return is0[lane] ? 0 : is1[lane] ? 1 : 2; };
    for (int i = 0; i < count; ++i) {
      WatertightRay& r = lane[i];
      r.origin = Vec3f(o[0][i], o[1][i], o[2][i]);
      r.kx = axis(i, kxIs0, kxIs1), r.ky = axis(i, kyIs0, kyIs1), r.kz = axis(i, kzIs0, kzIs1);
      r.sx = sx[i], r.sy = sy[i], r.sz = sz[i];
      if (kx < 0) kx = r.kx, ky = r.ky, kz = r.kz;
      uniform = uniform && r.kx == kx && r.ky == ky && r.kz == kz;
    }
    clearUnusedLanes(count);
  }
  // Lanes [count, W) zeroed.
  void clearUnusedLanes(int count) {
    for (int i = count; i < W; ++i) {
      for (int a = 0; a < 3; ++a) origin[a][i] = 0;
      kxIs0[i] = kxIs1[i] = kyIs0[i] = kyIs1[i] = kzIs0[i] = kzIs1[i] = 0;
      sx[i] = sy[i] = sz[i] = 0;
    }
  }
};

// A vertex (one per lane) in each lane's ray space: x and y sheared, z the unscaled depth (the
// scalar test's first steps). A vertex shared by several triangles is transformed once.
template <int W>
struct ShearedVertex {
  typename Lanes<W>::F x, y, z;
};

template <int W>
[[gnu::always_inline]] inline ShearedVertex<W> shear(const WatertightRays<W>& r, const typename Lanes<W>::F v[3]) {
  using L = Lanes<W>;
  using F = typename L::F;
  using I = typename L::I;
  F rel[3];  // vertex - origin
  for (int a = 0; a < 3; ++a) rel[a] = v[a] - r.origin[a];
  ShearedVertex<W> s;
  if (r.uniform) {
    s.z = rel[r.kz];
    s.x = rel[r.kx] - r.sx * s.z;
    s.y = rel[r.ky] - r.sy * s.z;
    return s;
  }
  auto pick = [&](I is0, I is1) { return L::select(is0, rel[0], L::select(is1, rel[1], rel[2])); };
  s.z = pick(r.kzIs0, r.kzIs1);
  s.x = pick(r.kxIs0, r.kxIs1) - r.sx * s.z;
  s.y = pick(r.kyIs0, r.kyIs1) - r.sy * s.z;
  return s;
}

// Per lane in `active`: intersects lane i's triangle (p0, p1, p2; each F[3], and the same
// vertices sheared by shear()) within (tMin[i], tMax[i]) as intersectTriangle would, and
// returns the lanes that hit, with t and the barycentrics. Inlined: called per triangle of a
// lattice leaf, out of line it passed its vectors through memory.
template <int W>
[[gnu::always_inline]] inline typename Lanes<W>::Mask intersectTriangles(
    const WatertightRays<W>& r, const typename Lanes<W>::F* p0, const typename Lanes<W>::F* p1,
    const typename Lanes<W>::F* p2, const ShearedVertex<W>& s0, const ShearedVertex<W>& s1,
    const ShearedVertex<W>& s2, typename Lanes<W>::F tMin, typename Lanes<W>::F tMax, typename Lanes<W>::Mask active,
    typename Lanes<W>::F* tOut, typename Lanes<W>::F* b0, typename Lanes<W>::F* b1, typename Lanes<W>::F* b2) {
  using L = Lanes<W>;
  using F = typename L::F;
  using I = typename L::I;
  using Mask = typename L::Mask;
  const F depth[3] = {s0.z, s1.z, s2.z};
  const F ax = s0.x, ay = s0.y, bx = s1.x, by = s1.y;
  const F cx = s2.x, cy = s2.y;
  const F u = cx * by - cy * bx;
  const F v = ax * cy - ay * cx;
  const F w = bx * ay - by * ax;
  const Mask onEdge = active & L::mask((u == 0.f) | (v == 0.f) | (w == 0.f));
  const F det = u + v + w;
  const I outside = ((u < 0.f) | (v < 0.f) | (w < 0.f)) & ((u > 0.f) | (v > 0.f) | (w > 0.f));
  const I badDet = (det == 0.f) | ~((det - det) == 0.f);  // zero, infinite or NaN
  const F az = r.sz * depth[0], bz = r.sz * depth[1], cz = r.sz * depth[2];
  const F tScaled = u * az + v * bz + w * cz;
  const I outOfRange = L::select(det < 0.f, (tScaled >= tMin * det) | (tScaled < tMax * det),
                                 (tScaled <= tMin * det) | (tScaled > tMax * det));
  Mask candidates = active & ~onEdge & ~L::mask(outside | badDet | outOfRange);
  Mask hits = 0, unsure = 0;
  if (candidates) {
    const F inv = 1.f / det;
    const F t = tScaled * inv;
    // The scalar test's error bound on t (pbrt-v4, 6.8.4), term for term.
    const F maxZ = L::max(L::abs(az), L::max(L::abs(bz), L::abs(cz)));
    const F maxZLength = L::max(L::abs(depth[0]), L::max(L::abs(depth[1]), L::abs(depth[2])));
    const F maxX = L::max(L::abs(ax), L::max(L::abs(bx), L::abs(cx)));
    const F maxY = L::max(L::abs(ay), L::max(L::abs(by), L::abs(cy)));
    const F deltaZ = gamma(3) * maxZ;
    const F deltaX = gamma(5) * (maxX + L::abs(r.sx) * maxZLength);
    const F deltaY = gamma(5) * (maxY + L::abs(r.sy) * maxZLength);
    const F deltaE = 2 * (gamma(2) * maxX * maxY + deltaY * maxX + deltaX * maxY);
    const F maxE = L::max(L::abs(u), L::max(L::abs(v), L::abs(w)));
    const F deltaT = 3 * (gamma(3) * maxE * maxZ + deltaE * maxZ + deltaZ * maxE) * L::abs(inv);
    // As the scalar test: the bound only for triangles the origin may lie on.
    const F nearest = L::min(az, L::min(bz, cz));
    const I ahead = (nearest > deltaZ) & (t > 0.f);
    const I inRange = (t > tMin) & (t <= tMax);
    hits = candidates & L::mask((ahead | (t > deltaT)) & inRange);
    // Lanes the bound cannot tell go to the scalar test (its double-precision look at the plane).
    unsure = candidates & ~hits & L::mask(inRange);
    if (hits) {
      const I take = L::fromMask(hits);
      *tOut = L::select(take, t, *tOut);
      *b0 = L::select(take, u * inv, *b0);
      *b1 = L::select(take, v * inv, *b1);
      *b2 = L::select(take, w * inv, *b2);
    }
  }
  for (Mask m = onEdge | unsure; m; m &= m - 1) {
    const int i = std::countr_zero(m);
    auto vertex = [&](const F* p) { return Vec3f(p[0][i], p[1][i], p[2][i]); };
    TriangleHit h;
    // The lane's ray with the origin the packet holds now (callers may move the lanes' origins
    // into a lattice's frame; the shear depends on the direction alone).
    WatertightRay lane = r.lane[i];
    lane.origin = Vec3f(r.origin[0][i], r.origin[1][i], r.origin[2][i]);
    if (!intersectTriangle(lane, vertex(p0), vertex(p1), vertex(p2), tMin[i], tMax[i], &h)) continue;
    hits |= Mask(1) << i;
    (*tOut)[i] = h.t, (*b0)[i] = h.b0, (*b1)[i] = h.b1, (*b2)[i] = h.b2;
  }
  return hits;
}

}  // namespace razor
