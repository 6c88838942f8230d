// The watertight ray/triangle test (triangle.h) for W rays at once, each lane with its own
// triangle (a geomorphed triangle differs per ray). Written step for step like the scalar test,
// so every lane computes the same bits; the rare lanes whose edge function is exactly zero in
// single precision (the double-precision recomputation and the tie-break) are handed to the
// scalar test, which decides them exactly as it would alone.
#pragma once

#include "razor/core/lanes.h"
#include "razor/intersect/triangle.h"

namespace razor {

// The per-ray part of the test for W rays: each lane's axis permutation and shear.
template <int W>
struct WatertightRays {
  using L = Lanes<W>;
  typename L::F origin[3]{};
  typename L::I kxIs0{}, kxIs1{}, kyIs0{}, kyIs1{}, kzIs0{}, kzIs1{};
  typename L::F sx{}, sy{}, sz{};
  WatertightRay lane[W];  // for the lanes the scalar test decides

  void set(int i, const WatertightRay& r) {
    lane[i] = r;
    for (int a = 0; a < 3; ++a) origin[a][i] = r.origin[a];
    kxIs0[i] = r.kx == 0 ? -1 : 0, kxIs1[i] = r.kx == 1 ? -1 : 0;
    kyIs0[i] = r.ky == 0 ? -1 : 0, kyIs1[i] = r.ky == 1 ? -1 : 0;
    kzIs0[i] = r.kz == 0 ? -1 : 0, kzIs1[i] = r.kz == 1 ? -1 : 0;
    sx[i] = r.sx, sy[i] = r.sy, sz[i] = r.sz;
  }
};

// W triangles' vertices, one triangle per lane.
template <int W>
struct TriangleLanes {
  typename Lanes<W>::F v[3][3];  // v[vertex][axis]
};

// Per lane in `active`: intersects lane i's triangle within (tMin[i], tMax[i]) as
// intersectTriangle would, and returns the lanes that hit, with t and the barycentrics.
template <int W>
typename Lanes<W>::Mask intersectTriangles(const WatertightRays<W>& r, const TriangleLanes<W>& tri,
                                           typename Lanes<W>::F tMin, typename Lanes<W>::F tMax,
                                           typename Lanes<W>::Mask active, typename Lanes<W>::F* tOut,
                                           typename Lanes<W>::F* b0, typename Lanes<W>::F* b1,
                                           typename Lanes<W>::F* b2) {
  using L = Lanes<W>;
  using F = typename L::F;
  using I = typename L::I;
  using Mask = typename L::Mask;
  F rel[3][3];  // vertex - origin
  for (int k = 0; k < 3; ++k)
    for (int a = 0; a < 3; ++a) rel[k][a] = tri.v[k][a] - r.origin[a];
  auto pick = [](const F* p, I is0, I is1) { return L::select(is0, p[0], L::select(is1, p[1], p[2])); };
  F sheared[3][2], depth[3];
  for (int k = 0; k < 3; ++k) {
    depth[k] = pick(rel[k], r.kzIs0, r.kzIs1);
    sheared[k][0] = pick(rel[k], r.kxIs0, r.kxIs1) - r.sx * depth[k];
    sheared[k][1] = pick(rel[k], r.kyIs0, r.kyIs1) - r.sy * depth[k];
  }
  const F ax = sheared[0][0], ay = sheared[0][1], bx = sheared[1][0], by = sheared[1][1];
  const F cx = sheared[2][0], cy = sheared[2][1];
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
  Mask hits = 0;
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
    hits = candidates & L::mask((t > deltaT) & (t > tMin) & (t <= tMax));
    if (hits) {
      const I take = L::fromMask(hits);
      *tOut = L::select(take, t, *tOut);
      *b0 = L::select(take, u * inv, *b0);
      *b1 = L::select(take, v * inv, *b1);
      *b2 = L::select(take, w * inv, *b2);
    }
  }
  for (Mask m = onEdge; m; m &= m - 1) {
    const int i = std::countr_zero(m);
    auto vertex = [&](int k) { return Vec3f(tri.v[k][0][i], tri.v[k][1][i], tri.v[k][2][i]); };
    TriangleHit h;
    if (!intersectTriangle(r.lane[i], vertex(0), vertex(1), vertex(2), tMin[i], tMax[i], &h)) continue;
    hits |= Mask(1) << i;
    (*tOut)[i] = h.t, (*b0)[i] = h.b0, (*b1)[i] = h.b1, (*b2)[i] = h.b2;
  }
  return hits;
}

}  // namespace razor
