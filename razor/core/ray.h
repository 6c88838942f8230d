// Rays with differentials (Igehy 1999) and the continuous, isotropic scale along a ray that
// picks the level of detail (paper 4.1.1).
#pragma once

#include <algorithm>
#include <cmath>

#include "razor/core/vecmath.h"

namespace razor {

enum class RayType : uint8_t { Camera, AreaShadow, PointShadow, Reflection, AmbientOcclusion, Count };
constexpr const char* rayTypeName(RayType t) {
  constexpr const char* names[] = {"camera", "area_shadow", "point_shadow", "reflection",
                                   "ambient_occlusion"};
  return names[static_cast<int>(t)];
}

struct Ray {
  Vec3f origin;
  Vec3f direction;  // not necessarily unit length
  float tMin = 0;
  float tMax = kInfinity;
  Vec3f at(float t) const { return origin + direction * t; }
};

// The neighbour rays one step away along two directions (one pixel right and one pixel down
// for camera rays), as offsets of origin and direction.
struct RayDifferential {
  Vec3f dOriginX, dDirectionX;
  Vec3f dOriginY, dDirectionY;
  // The scale already reached at the ray's origin (the footprint at the last intersection);
  // zero for camera rays.
  float originScale = 0;
};

// The isotropic world-space scale of a ray's beam at parameter t (paper 4.1.1): the smaller of
// the two footprint widths, measured perpendicular to the ray, and never below the origin's
// scale. By taking the smaller width we tessellate at or above the rate each direction asks
// for. Each width is |a + b t|, with a and b the parts of the differential's origin and
// direction offsets perpendicular to the ray: the one formula that picks the level of detail
// (geometry/lod.h builds on it) and sizes shading footprints.
struct BeamWidth {
  Vec3f ax, bx, ay, by;  // perpendicular parts of dOriginX, dDirectionX, dOriginY, dDirectionY
  float originScale = 0;
  float originScale2 = 0;

  BeamWidth() = default;
  BeamWidth(const Ray& ray, const RayDifferential& d) : originScale(d.originScale) {
    const Vec3f u = normalize(ray.direction);
    auto perp = [&](Vec3f v) { return v - u * dot(v, u); };
    ax = perp(d.dOriginX); bx = perp(d.dDirectionX);
    ay = perp(d.dOriginY); by = perp(d.dDirectionY);
    originScale2 = d.originScale * d.originScale;
  }
  // The square of the width at t (no square root where only levels are compared).
  float squared(float t) const {
    const Vec3f x = ax + bx * t, y = ay + by * t;
    float w2 = std::min(dot(x, x), dot(y, y));
    if (std::isnan(w2)) w2 = originScale2;
    return std::max(w2, originScale2);
  }
  float at(float t) const {
    const float w2 = squared(t);
    return std::isfinite(w2) ? std::sqrt(w2) : originScale;
  }
};

}  // namespace razor
