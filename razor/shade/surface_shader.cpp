#include "razor/shade/surface_shader.h"

#include <cmath>
#include <memory>

#include "razor/geometry/levels.h"

namespace razor {

namespace {

Vec3f orientLike(Vec3f n, Vec3f ref) { return dot(n, ref) < 0 ? -n : n; }

Vec2f finiteOr0(Vec2f v) { return std::isfinite(v.x) && std::isfinite(v.y) ? v : Vec2f{0, 0}; }

}  // namespace

Vec3f bumpedNormal(Vec3f n, Vec3f tu, Vec3f tv, float dhu, float dhv) {
  const Vec3f flat = cross(tu, tv);
  const Vec3f bumped = cross(tu + n * dhu, tv + n * dhv);
  const float lf = length(flat), lb = length(bumped);
  if (!(lf > 0) || !(lb > 0)) return n;
  const Vec3f r = n + orientLike(bumped / lb, n) - orientLike(flat / lf, n);
  const float lr = length(r);
  return lr > 0 && std::isfinite(lr) ? r / lr : n;
}

// ---------------------------------------------------------------------------------------------
// Phase one over a lattice

uint64_t shadeGridVertices(const TextureMaps& maps, int material, int nu, int nv, const Vec3f* position,
                           const PackedNormal* normal, const Vec2f* uv, float cellsU, float cellsV, int i0, int j0,
                           int i1, int j1, Vec3f* albedoOut, Vec3f* normalOut) {
  const size_t row = size_t(nu + 1);
  const int cols = i1 - i0 + 1;
  const bool texture = maps.hasAlbedo(material) && albedoOut;
  const bool bump = maps.hasBump(material) && normalOut;
  // Heights over the rectangle and its ring of neighbours (clamped to the lattice).
  const int hi0 = std::max(i0 - 1, 0), hj0 = std::max(j0 - 1, 0), hi1 = std::min(i1 + 1, nu), hj1 = std::min(j1 + 1, nv);
  const int hcols = hi1 - hi0 + 1;
  std::unique_ptr<float[]> height(bump ? new float[size_t(hcols) * size_t(hj1 - hj0 + 1)] : nullptr);
  auto h = [&](int i, int j) -> float& { return height[size_t(j - hj0) * hcols + size_t(i - hi0)]; };
  uint64_t lookups = 0;
  // The filter footprint of a vertex: one grid cell along u and along v in texture space (the
  // band limit the grid's sampling rate allows), from its neighbours' coordinates.
  for (int j = hj0; j <= hj1; ++j)
    for (int i = hi0; i <= hi1; ++i) {
      const bool inside = i >= i0 && i <= i1 && j >= j0 && j <= j1;
      if (!inside && !bump) continue;
      const int u0 = std::max(i - 1, 0), u1 = std::min(i + 1, nu);
      const int v0 = std::max(j - 1, 0), v1 = std::min(j + 1, nv);
      const size_t v = size_t(j) * row + size_t(i);
      const Vec2f du = u1 > u0 ? (uv[size_t(j) * row + u1] - uv[size_t(j) * row + u0]) * (cellsU / float(u1 - u0)) : Vec2f{};
      const Vec2f dv = v1 > v0 ? (uv[size_t(v1) * row + i] - uv[size_t(v0) * row + i]) * (cellsV / float(v1 - v0)) : Vec2f{};
      if (texture && inside) albedoOut[size_t(j - j0) * cols + size_t(i - i0)] = maps.albedo(material, uv[v], du, dv), ++lookups;
      if (bump) h(i, j) = maps.bumpScale(material) * maps.height(material, uv[v], du, dv), ++lookups;
    }
  if (bump)
    // Derivatives by differences with the grid neighbours (central; one-sided at the lattice's
    // border).
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) {
        const int u0 = std::max(i - 1, 0), u1 = std::min(i + 1, nu);
        const int w0 = std::max(j - 1, 0), w1 = std::min(j + 1, nv);
        const size_t v = size_t(j) * row + size_t(i);
        normalOut[size_t(j - j0) * cols + size_t(i - i0)] =
            bumpedNormal(normal[v].unpack(), position[size_t(j) * row + u1] - position[size_t(j) * row + u0],
                         position[size_t(w1) * row + i] - position[size_t(w0) * row + i], h(u1, j) - h(u0, j),
                         h(i, w1) - h(i, w0));
      }
  return lookups;
}

// ---------------------------------------------------------------------------------------------
// Hit-point shading

SurfacePoint shadeHitPoint(const TextureMaps& maps, const Ray& ray, const RayDifferential& diff,
                           const SurfaceHit& hit, SurfacePoint base, ThreadCounters& counters) {
  const int m = hit.material;
  const bool texture = maps.hasAlbedo(m), bump = maps.hasBump(m);
  // The surface's (u, v) parametrisation from the hit triangle (the blended one the ray saw).
  Vec3f dpdu(0.f), dpdv(0.f);
  Vec2f dudx{}, dudy{};  // (du, dv) per step of the differential's x and y neighbours
  if (hit.lattice) {
    const LevelLattice& L = *hit.lattice;
    Vec3f p[3];
    Vec2f t[3];
    for (int a = 0; a < 3; ++a) {
      const uint32_t v = hit.vertex[a];
      const float w = hit.blend[a];
      p[a] = w >= 1 ? L.position[v] : L.coarsePosition[v] + (L.position[v] - L.coarsePosition[v]) * w;
      t[a] = w >= 1 ? L.uv[v] : L.coarseUv[v] + (L.uv[v] - L.coarseUv[v]) * w;
    }
    const Vec2f d02 = t[0] - t[2], d12 = t[1] - t[2];
    const Vec3f p02 = p[0] - p[2], p12 = p[1] - p[2];
    const float det = d02.x * d12.y - d02.y * d12.x;
    if (std::abs(det) > 1e-12f) {
      const float inv = 1 / det;
      dpdu = (p02 * d12.y - p12 * d02.y) * inv;
      dpdv = (p12 * d02.x - p02 * d12.x) * inv;
    }
    // The neighbour rays meet the tangent plane at p + dpdx, p + dpdy (Igehy 1999; pbrt-v4's
    // SurfaceInteraction::ComputeDifferentials), and (du, dv) solves dpdu du + dpdv dv = dp in
    // the least-squares sense.
    const Vec3f n = hit.geometricNormal;
    const float d = dot(n, hit.position);
    auto onPlane = [&](Vec3f dOrigin, Vec3f dDirection) {
      const Vec3f o = ray.origin + dOrigin, dir = ray.direction + dDirection;
      const float tt = (d - dot(n, o)) / dot(n, dir);
      return o + dir * tt - hit.position;
    };
    const Vec3f dpdx = onPlane(diff.dOriginX, diff.dDirectionX), dpdy = onPlane(diff.dOriginY, diff.dDirectionY);
    const float a00 = dot(dpdu, dpdu), a01 = dot(dpdu, dpdv), a11 = dot(dpdv, dpdv);
    const float invDet = 1 / (a00 * a11 - a01 * a01);
    auto solve = [&](Vec3f dp) {
      const float b0 = dot(dpdu, dp), b1 = dot(dpdv, dp);
      return finiteOr0(Vec2f{invDet * (a11 * b0 - a01 * b1), invDet * (a00 * b1 - a01 * b0)});
    };
    dudx = solve(dpdx);
    dudy = solve(dpdy);
  }
  SurfacePoint s = base;
  uint64_t lookups = 0;
  if (texture) s.albedo = maps.albedo(m, hit.uv, dudx, dudy), ++lookups;
  if (bump) {
    // The shader two more times, one footprint step along u and along v (pbrt's BumpMap); only
    // its height is needed there, so the colour is looked up once.
    float du = 0.5f * (std::abs(dudx.x) + std::abs(dudy.x)), dv = 0.5f * (std::abs(dudx.y) + std::abs(dudy.y));
    if (!(du > 0)) du = 5e-4f;
    if (!(dv > 0)) dv = 5e-4f;
    const float k = maps.bumpScale(m);
    const float h0 = maps.height(m, hit.uv, dudx, dudy);
    const float hu = maps.height(m, hit.uv + Vec2f{du, 0}, dudx, dudy);
    const float hv = maps.height(m, hit.uv + Vec2f{0, dv}, dudx, dudy);
    lookups += 3;
    s.normal = bumpedNormal(base.normal, dpdu * du, dpdv * dv, k * (hu - h0), k * (hv - h0));
  }
  counters.textureLookups += lookups;
  counters.shaderEvaluations += bump ? 3 : 1;
  return s;
}

}  // namespace razor
