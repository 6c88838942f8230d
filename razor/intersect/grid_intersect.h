// Rays against one grid of a GridStore (geometry/grid.h): its BVH front to back, each cell's two
// triangles tested watertight (intersect/triangle.h). The eager reference engine's test
// (testing/uniform_grid_engine) and the tessellation tests use it; the multiresolution engine
// tests its lattices through intersect/geomorph.h.
#pragma once

#include "razor/geometry/grid.h"
#include "razor/intersect/triangle.h"

namespace razor {

// Closest hit of the ray with grid g within (ray.tMin, hit->t); updates hit when closer.
bool intersectGrid(const GridStore& store, uint32_t g, const Ray& ray, const WatertightRay& wray, const Vec3f& invDir,
                   GridHit* hit);
// Any hit within (ray.tMin, ray.tMax).
bool occludedGrid(const GridStore& store, uint32_t g, const Ray& ray, const WatertightRay& wray, const Vec3f& invDir);

}  // namespace razor
