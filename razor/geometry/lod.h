// A ray's level of detail from its differentials (paper 4.1.1 and 4.1.3): the continuous level
// lambda(t) along the ray, the segments of [tMin, tMax] where its fine level ceil(lambda) is
// constant, and the per-vertex geomorph weight of a level pair (scalar and lane-wise). What the
// engine (accel/multires_engine.h) and the geomorph kernels (intersect/geomorph*.h) share.
#pragma once

#include <algorithm>
#include <array>
#include <cmath>

#include "razor/core/lanes.h"
#include "razor/core/ray.h"
#include "razor/geometry/levels.h"

namespace razor {

// The frame's level scales: level l is asked for where the ray's scale falls below
// E_0 / (m 2^l), with m the wanted micropolygon edge in units of the ray's scale.
struct LevelScales {
  int count = 1;                        // levels 0 .. count - 1
  float logE0m = 0;                     // log2(E_0 / m): one logarithm per frame, not per ray
  std::array<double, kMaxLevels> scale{};  // E_0 / (m 2^l)
  std::array<float, kMaxLevels> scale2{};  // and its square
  LevelScales() = default;
  LevelScales(const LevelSet& levels, float micropolygonPixels);
};

// A ray's segment: [t0, t1] intersected with the level pair (fine - 1, fine); fine 0 is level 0
// alone.
struct LodSegment {
  float t0, t1;
  int fine;
};
constexpr int kMaxLodSegments = 2 * 2 * (kMaxLevels - 1) + 2;

// lambda(t) = log2(E_0 / m) - log2(s(t)), with s(t) the ray's BeamWidth (core/ray.h).
struct RayLod : BeamWidth {
  Vec3f origin, direction;
  float invDirectionLength2;
  float logE0m;
  float maxLevel;
  // The beam has no width at the ray's origin (camera and light rays from a pinhole): decided
  // once here, read by every widening and segment rule (a Vec3f comparison per use was a tenth
  // of a camera ray's setup).
  bool pinhole;

  RayLod() = default;  // set field by field (the packets' lane-wise setup)
  RayLod(const Ray& ray, const RayDifferential& d, const LevelScales& scales)
      : BeamWidth(ray, d), origin(ray.origin), direction(ray.direction) {
    invDirectionLength2 = 1 / dot(ray.direction, ray.direction);
    logE0m = scales.logE0m;
    maxLevel = float(scales.count - 1);
    pinhole = ax == Vec3f(0.f) && ay == Vec3f(0.f);
  }
  float lambda(float t) const {
    const float l = logE0m - 0.5f * std::log2(squared(t));
    if (std::isnan(l)) return maxLevel;  // no usable scale: full detail
    return std::clamp(l, 0.f, maxLevel);
  }
  // The geomorph weight clamp(lambda(t) - c, 0, 1) of the pair (c, c + 1), given the inverse
  // square of the coarse level's scale; the logarithm only where it is strictly inside (0, 1).
  // lambda - c = -log2(s / coarseScale) = -0.5 log2(s2 / coarseScale2): the ratio form makes
  // the ends exact (w = 0 at the ratio 1, w = 1 at 1/4), so the fast logarithm keeps the weight
  // continuous where the pair starts and ends.
  float weight(float t, float invCoarseScale2) const {
    const float r = squared(t) * invCoarseScale2;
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
    if (pinhole) return std::abs(t);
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

// The ray's segments where ceil(lambda) is constant, front to back (before any widening), every
// ray at `fixedLevel` when it is >= 0; returns their count (at most kMaxLodSegments).
int lodSegments(const Ray& ray, const RayLod& lod, const LevelScales& scales, int fixedLevel, LodSegment* out);

// RayLod::project and RayLod::weight for W rays at once, lane for lane the scalar bits (the
// packet kernels' blend weights).
template <int W>
struct RayLodLanes {
  using L = Lanes<W>;
  using F = typename L::F;
  // Set by set(direction, diffs, count), which clears the lanes past count (vector steps read all W).
  F invDirectionLength2, ax[3], bx[3], ay[3], by[3], originScale2;

  // Lanes [0, count) from their rays' directions and differentials at once: BeamWidth's
  // perpendicular parts and RayLod's 1 / |direction|^2 as vector steps (the same operations in
  // the same order, so lane for lane the bits of the scalar RayLod), the other lanes cleared.
  void set(const F direction[3], const RayDifferential* const* diffs, int count) {
    F v[4][3], scale;
    constexpr RayDifferential kNone{};  // lanes past count: zeros (then cleared)
    for (int i = 0; i < W; ++i) {
      const RayDifferential& d = i < count ? *diffs[i] : kNone;
      for (int a = 0; a < 3; ++a)
        v[0][a][i] = d.dOriginX[a], v[1][a][i] = d.dDirectionX[a], v[2][a][i] = d.dOriginY[a], v[3][a][i] = d.dDirectionY[a];
      scale[i] = d.originScale;
    }
    const F* dir = direction;
    const F length2 = dir[0] * dir[0] + dir[1] * dir[1] + dir[2] * dir[2];  // dot(d, d)
    const F length = L::sqrt(length2);
    F u[3];
    for (int a = 0; a < 3; ++a) u[a] = dir[a] / length;  // normalize
    F* out[4] = {ax, bx, ay, by};
    for (int k = 0; k < 4; ++k) {
      const F along = v[k][0] * u[0] + v[k][1] * u[1] + v[k][2] * u[2];  // perp: v - u dot(v, u)
      for (int a = 0; a < 3; ++a) out[k][a] = v[k][a] - u[a] * along;
    }
    invDirectionLength2 = 1.f / length2;
    originScale2 = scale * scale;
    clearUnusedLanes(count);
  }
  // Lane i as the scalar RayLod of its ray (origin, direction and differential's scale given).
  RayLod lane(int i, Vec3f origin, Vec3f direction, float originScale, const LevelScales& scales) const {
    RayLod r;
    for (int a = 0; a < 3; ++a) r.ax[a] = ax[a][i], r.bx[a] = bx[a][i], r.ay[a] = ay[a][i], r.by[a] = by[a][i];
    r.originScale = originScale;
    r.originScale2 = originScale2[i];
    r.origin = origin, r.direction = direction;
    r.invDirectionLength2 = invDirectionLength2[i];
    r.logE0m = scales.logE0m;
    r.maxLevel = float(scales.count - 1);
    r.pinhole = r.ax == Vec3f(0.f) && r.ay == Vec3f(0.f);
    return r;
  }
  // Lanes [count, W) zeroed.
  void clearUnusedLanes(int count) {
    for (int i = count; i < W; ++i) {
      for (int a = 0; a < 3; ++a) ax[a][i] = bx[a][i] = ay[a][i] = by[a][i] = 0;
      invDirectionLength2[i] = originScale2[i] = 0;
    }
  }
  // Where p projects onto each lane's ray (never behind its origin), origins `o` and directions
  // `dir` given in p's frame.
  F project(Vec3f p, const F* o, const F* dir) const {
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
};

}  // namespace razor
