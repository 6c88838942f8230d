// Rays with differentials (Igehy 1999) and the continuous, isotropic scale along a ray that
// picks the level of detail (paper 4.1.1).
#pragma once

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

// The isotropic world-space scale of a ray's beam at parameter t: the smaller of the two
// footprint widths, measured perpendicular to the ray, and never below the origin's scale. By
// taking the smaller width we tessellate at or above the rate each direction asks for.
struct RayScale {
  Vec3f unitDirection;
  float directionLength = 1;
  RayDifferential diff;

  RayScale() = default;
  RayScale(const Ray& ray, const RayDifferential& d)
      : unitDirection(normalize(ray.direction)), directionLength(length(ray.direction)), diff(d) {}

  float widthAlong(Vec3f dOrigin, Vec3f dDirection, float t) const {
    // Neighbour offset at the same parameter t, with the component along the ray removed.
    Vec3f offset = dOrigin + dDirection * t;
    Vec3f perpendicular = offset - unitDirection * dot(offset, unitDirection);
    return length(perpendicular);
  }
  float at(float t) const {
    float w = std::min(widthAlong(diff.dOriginX, diff.dDirectionX, t),
                       widthAlong(diff.dOriginY, diff.dDirectionY, t));
    w = std::max(w, diff.originScale);
    return std::isfinite(w) ? w : diff.originScale;
  }
};

}  // namespace razor
