// The surface shader (paper 4.3's view-independent shading): surface colour from a texture map
// and normals bumped by a bump map, evaluated two ways. At the vertices of a grid (phase one of
// split shading, phase_one.h): the texture filtered at the grid's own scale, bump derivatives
// from discrete differences on the grid. At a hit point instead (hit-point shading, the
// hit_shading variant, as a conventional ray tracer shades): the texture filtered over the ray's
// footprint, the bump derivatives from three evaluations of the shader per hit (Gritz and Hahn
// 1996).
//
// Displacement, the third view-independent input, is applied where the grid is made
// (geometry/): displaced lattices carry normals from their own micro-geometry, and the shader
// bumps those.
#pragma once

#include <cstdint>

#include "razor/accel/accelerator.h"
#include "razor/core/stats.h"
#include "razor/shade/texture.h"

namespace razor {

// What the surface shader gives phase two.
struct SurfacePoint {
  Vec3f albedo;
  Vec3f normal;  // unit shading normal (bumped)
};

// Phase one over vertices [i0, i1] x [j0, j1] of a lattice's vertex arrays (nu x nv cells; the
// fine vertices, or the coarse points): `cellsU` and `cellsV` scale the uv spacing between
// neighbours to the grid's own cell (2 where the coarse level has half the rate). Writes albedo
// (when the material has a texture) and normal (bump) for those vertices, row-major; the bump
// differences reach one vertex beyond the rectangle, so neighbouring grids agree on their
// shared border. Returns the texture lookups made.
uint64_t shadeGridVertices(const TextureMaps& maps, int material, int nu, int nv, const Vec3f* position,
                           const PackedNormal* normal, const Vec2f* uv, float cellsU, float cellsV, int i0, int j0,
                           int i1, int j1, Vec3f* albedoOut, Vec3f* normalOut);

// Hit-point shading: the surface shader at the hit itself, filtered over the ray's footprint;
// with a bump map, three evaluations (at the hit and one footprint step along u and along v).
SurfacePoint shadeHitPoint(const TextureMaps& maps, const Ray& ray, const RayDifferential& diff,
                           const SurfaceHit& hit, SurfacePoint base, ThreadCounters& counters);

// The bumped normal from tangents tu, tv (positions apart along u and v), the height
// differences dhu, dhv over the same spans, and the smooth normal n: n plus the change that
// the height field makes to the tangent-plane normal.
Vec3f bumpedNormal(Vec3f n, Vec3f tu, Vec3f tv, float dhu, float dhv);

}  // namespace razor
