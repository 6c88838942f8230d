// The visibility engine seen by shading: closest hit and any hit. Razor's own engine (grids in
// a kD-tree) implements it, and the Embree variant replaces only this, so comparisons measure
// the architecture and not two shading codes.
#pragma once

#include "razor/core/ray.h"

namespace razor {

struct LevelLattice;

// What shading needs to know about a hit.
struct SurfaceHit {
  float t = kInfinity;
  Vec3f position;       // from barycentrics, not origin + t * direction (smaller error)
  Vec3f positionError;  // conservative absolute error bound of `position`
  // How far the same surface may lie from `position` for another ray: rays at other scales see
  // other blends of the two levels (multiresolution engines; 0 for fixed tessellations).
  // Rays leaving the surface start at least this far off it.
  float lodSlack = 0;
  Vec3f geometricNormal;  // unit, of the hit triangle
  Vec3f shadingNormal;    // unit, interpolated
  Vec2f uv;
  int material = 0;
  // The grid vertices the hit interpolates, for split-phase shading (paper 4.3; shade/
  // phase_one.h): the hit triangle's vertices in `lattice` (row-major indices), their
  // barycentric weights and their geomorph weights (1: the fine vertex, 0: its coarse point;
  // a blended vertex lies at coarse + w (fine - coarse)). Engines without lattices leave
  // `lattice` null, and shading then evaluates at the hit point.
  const LevelLattice* lattice = nullptr;
  uint32_t vertex[3] = {0, 0, 0};
  float barycentric[3] = {1, 0, 0};
  float blend[3] = {1, 1, 1};
};

// One crossing of a ray with the surface an engine's closest-hit query weighs, for the verifier
// (razor/verify): misses, double hits and wrong closest hits are counted from these.
struct SurfaceCrossing {
  float t = 0;
  Vec3f normal;           // the crossed triangle's (p1 - p0) x (p2 - p0), unnormalised: its winding
  uint64_t surface = 0;   // which surface piece (a lattice, an Embree geometry): unique in the frame
  uint32_t element = 0;   // which micro-triangle of it
  int level = -1;         // multiresolution: the fine level of the pair that was crossed (-1: none)
  int segment = 0;        // multiresolution: the ray's level-of-detail segment (window) it lies in
  float segmentT0 = 0, segmentT1 = kInfinity;  // that segment
  float windowLo = 0, windowHi = kInfinity;    // and its window (the segment widened by the overlap)
  bool hasVertices = false;
  Vec3f vertex[3];        // the triangle as intersected (blended), where the engine knows it
  // The largest coordinate the triangle test saw (the ray's origin and the triangle, in the
  // engine's frame): the test rounds t by a few ulps of this, not of t (an origin 0.7 from its
  // frame rounds a crossing 0.01 ahead by 6e-6 of t).
  float coordinateScale = 0;
};

class Accelerator {
 public:
  virtual ~Accelerator() = default;
  // The closest hit within (ray.tMin, ray.tMax); the differential is for level of detail.
  virtual bool intersect(const Ray& ray, const RayDifferential& diff, SurfaceHit* hit) const = 0;
  // Whether anything blocks the ray within (ray.tMin, ray.tMax).
  virtual bool occluded(const Ray& ray, const RayDifferential& diff) const = 0;
  // Any hit for each of `count` rays (blocked[i]), e.g. the shadow and AO rays of a camera
  // packet's hits (Integrator::shade groups them). Engines that trace packets override it; the answers equal occluded() ray by ray.
  virtual void occludedPacket(const Ray* rays, const RayDifferential* diffs, int count, bool* blocked) const {
    for (int i = 0; i < count; ++i) blocked[i] = occluded(rays[i], diffs[i]);
  }
  // The closest hit of each of `count` rays (found[i], hits[i] where found), e.g. the camera
  // rays of a block of pixels. Engines that trace packets override it; the answers equal
  // intersect() ray by ray (Razor's bit for bit; Embree's coherent packets hit the same
  // primitive but may round t and the barycentrics a few ulps differently, EmbreePackets).
  virtual void intersectPacket(const Ray* rays, const RayDifferential* diffs, int count, SurfaceHit* hits,
                               bool* found) const {
    for (int i = 0; i < count; ++i) found[i] = intersect(rays[i], diffs[i], &hits[i]);
  }
};

// Componentwise 1 / direction; a zero component gives +-infinity, as slab tests need.
inline Vec3f reciprocal(Vec3f d) { return {1.f / d.x, 1.f / d.y, 1.f / d.z}; }

}  // namespace razor
