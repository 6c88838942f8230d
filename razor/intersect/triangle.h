// Watertight ray/triangle intersection (Woop, Benthin and Wald 2013) with a tie-breaking rule.
// The edge functions of a shared edge are computed from the same sheared coordinates on both
// sides, so no ray slips between two triangles; an edge function that is zero in single
// precision is recomputed in double. One that is exactly zero even then (the ray passes exactly
// through an edge or a vertex) is decided by a symbolic perturbation of the ray, as if it were
// moved by (eps, eps^2) in the sheared plane: the moved ray lies strictly inside exactly one
// triangle of a fan, so a ray through a shared edge or vertex hits exactly one triangle there.
#pragma once

#include <algorithm>
#include <cmath>

#include "razor/core/ray.h"

namespace razor {

// The per-ray part of the test: the axis permutation and shear that map the ray direction to
// +z. Computed once per ray, reused for every triangle it meets.
struct WatertightRay {
  Vec3f origin;
  int kx, ky, kz;
  float sx, sy, sz;

  WatertightRay() : origin(0.f), kx(0), ky(1), kz(2), sx(0), sy(0), sz(1) {}  // the ray along +z
  explicit WatertightRay(const Ray& ray) : origin(ray.origin) {
    Vec3f ad = abs(ray.direction);
    kz = maxDimension(ad);
    kx = (kz + 1) % 3;
    ky = (kx + 1) % 3;
    if (ray.direction[kz] < 0) std::swap(kx, ky);  // keep the winding
    sx = ray.direction[kx] / ray.direction[kz];
    sy = ray.direction[ky] / ray.direction[kz];
    sz = 1.f / ray.direction[kz];
  }
};

struct TriangleHit {
  float t;
  float b0, b1, b2;  // barycentric weights of v0, v1, v2
};

// Whether the ray's origin lies off the triangle's plane, on the side the ray leaves from, by
// more than a point placed on the plane in float could (a ray spawned at a hit point is such a
// point: it must not hit the triangle it left). Decided in double from the same float vertices,
// origin and shear: for the rays whose float error bound on t cannot tell, which grows with the
// vertices' spread over det and so rejects a sliver's true hits from close by (a 1e-2-thick
// box's side face, 4e-3 away: a bound of 5e-3).
inline bool originClearOfPlane(const WatertightRay& r, Vec3f v0, Vec3f v1, Vec3f v2) {
  double a[3], e1[3], e2[3], d[3];
  double scale = 0;
  for (int k = 0; k < 3; ++k) {
    a[k] = double(v0[k]) - double(r.origin[k]);  // exact: a difference of two floats
    e1[k] = double(v1[k]) - double(v0[k]);
    e2[k] = double(v2[k]) - double(v0[k]);
    scale = std::max({scale, double(std::abs(v0[k])), double(std::abs(v1[k])), double(std::abs(v2[k])),
                      double(std::abs(r.origin[k]))});
  }
  // The direction the sheared test traces: (sx, sy, 1) / sz in the (kx, ky, kz) axes.
  d[r.kx] = double(r.sx) / r.sz;
  d[r.ky] = double(r.sy) / r.sz;
  d[r.kz] = 1.0 / r.sz;
  const double n[3] = {e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]};
  const double nd = n[0] * d[0] + n[1] * d[1] + n[2] * d[2];
  if (!(std::abs(nd) > 0)) return false;
  const double t = (n[0] * a[0] + n[1] * a[1] + n[2] * a[2]) / nd;  // to the plane along the ray
  // A point put on the plane in float is off it by a few half-ulps of the coordinates' scale in
  // each axis: along the ray, that over the cosine.
  const double placed = 4 * 0x1p-24 * scale * (std::abs(n[0]) + std::abs(n[1]) + std::abs(n[2])) / std::abs(nd);
  return t > placed;
}

// Intersects the triangle (v0, v1, v2) within (tMin, tMax). Both sides count as hits;
// degenerate (zero-area) triangles never hit.
inline bool intersectTriangle(const WatertightRay& r, Vec3f v0, Vec3f v1, Vec3f v2, float tMin,
                              float tMax, TriangleHit* hit) {
  const Vec3f a = v0 - r.origin, b = v1 - r.origin, c = v2 - r.origin;
  const float ax = a[r.kx] - r.sx * a[r.kz], ay = a[r.ky] - r.sy * a[r.kz];
  const float bx = b[r.kx] - r.sx * b[r.kz], by = b[r.ky] - r.sy * b[r.kz];
  const float cx = c[r.kx] - r.sx * c[r.kz], cy = c[r.ky] - r.sy * c[r.kz];
  float u = cx * by - cy * bx;
  float v = ax * cy - ay * cx;
  float w = bx * ay - by * ax;
  if (u == 0.f || v == 0.f || w == 0.f) {
    // On an edge in single precision: decide it exactly enough in double.
    u = float(double(cx) * double(by) - double(cy) * double(bx));
    v = float(double(ax) * double(cy) - double(ay) * double(cx));
    w = float(double(bx) * double(ay) - double(by) * double(ax));
  }
  const float det = u + v + w;
  // Sign of an edge function under the perturbation (eps, eps^2): for E(p) = E0 + cross(p, d)
  // with d the edge vector, the perturbed E has the sign of d.y, or of -d.x when d.y is zero.
  auto tieBreak = [](float e, float dx, float dy) {
    if (e != 0.f) return e;
    return dy != 0.f ? dy : -dx;
  };
  const float su = tieBreak(u, cx - bx, cy - by);
  const float sv = tieBreak(v, ax - cx, ay - cy);
  const float sw = tieBreak(w, bx - ax, by - ay);
  if ((su < 0 || sv < 0 || sw < 0) && (su > 0 || sv > 0 || sw > 0)) return false;
  if (det == 0.f || !std::isfinite(det)) return false;
  const float az = r.sz * a[r.kz], bz = r.sz * b[r.kz], cz = r.sz * c[r.kz];
  const float tScaled = u * az + v * bz + w * cz;
  // Compare t against the range without dividing, respecting the sign of det.
  if (det < 0 ? (tScaled >= tMin * det || tScaled < tMax * det)
              : (tScaled <= tMin * det || tScaled > tMax * det))
    return false;
  const float inv = 1.f / det;
  const float t = tScaled * inv;
  // t is a convex combination of the vertices' depths az, bz, cz (the barycentrics share det's
  // sign): a triangle lying wholly ahead of the origin, beyond the depths' rounding, is hit
  // ahead of it, whatever t's own error. Only a triangle the origin may lie on needs the bound
  // below; applied to every triangle it rejected true hits at grazing angles from far away
  // (t's bound grows with the distance over det, and det -> 0 at grazing), so a ray entering a
  // closed surface there could miss the way out.
  const float maxZ = maxComponent(abs(Vec3f(az, bz, cz)));
  const float deltaZ = gamma(3) * maxZ;
  const bool ahead = std::min(az, std::min(bz, cz)) > deltaZ && t > 0;
  if (!ahead) {
    // A ray that starts on the triangle (a spawned ray whose origin carries no error to offset,
    // e.g. on a plane through 0) may compute a tiny positive t from rounding alone: accept t
    // only beyond its own error bound (pbrt-v4, 6.8.4).
    // Units matter when directions are not unit length: the sheared x and y are lengths, the
    // scaled z is in units of t, so the error of x' = x - sx z is bounded with the unscaled z
    // (pbrt adds the scaled z there, which rejects true hits on tiny scenes with short directions).
    const float maxZLength = maxComponent(abs(Vec3f(a[r.kz], b[r.kz], c[r.kz])));
    const float maxX = maxComponent(abs(Vec3f(ax, bx, cx)));
    const float maxY = maxComponent(abs(Vec3f(ay, by, cy)));
    const float deltaX = gamma(5) * (maxX + std::abs(r.sx) * maxZLength);
    const float deltaY = gamma(5) * (maxY + std::abs(r.sy) * maxZLength);
    const float deltaE = 2 * (gamma(2) * maxX * maxY + deltaY * maxX + deltaX * maxY);
    const float maxE = maxComponent(abs(Vec3f(u, v, w)));
    const float deltaT = 3 * (gamma(3) * maxE * maxZ + deltaE * maxZ + deltaZ * maxE) * std::abs(inv);
    if (!(t > deltaT) && !originClearOfPlane(r, v0, v1, v2)) return false;
  }
  hit->t = t;
  hit->b0 = u * inv;
  hit->b1 = v * inv;
  hit->b2 = w * inv;
  return t > tMin && t <= tMax;
}

}  // namespace razor
