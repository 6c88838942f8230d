#include "razor/shade/secondary_rays.h"

#include <cmath>

namespace razor {

RayDifferential areaLightDifferential(float footprint, Vec3f stepX, Vec3f stepY) {
  RayDifferential d;
  d.originScale = footprint;
  d.dDirectionX = stepX;  // the neighbour rays leave the same point for the neighbouring samples
  d.dDirectionY = stepY;
  return d;
}

RayDifferential hemisphereDifferential(float footprint, Vec3f direction, int rays) {
  RayDifferential d;
  d.originScale = footprint;
  const float spacing = std::sqrt(2 * kPi / float(std::max(rays, 1))) * length(direction);
  Vec3f s, t;
  coordinateSystem(normalize(direction), &s, &t);
  d.dDirectionX = s * spacing;
  d.dDirectionY = t * spacing;
  return d;
}

RayDifferential reflectedDifferential(const Ray& ray, const RayDifferential& diff, float t, Vec3f n,
                                      float footprint) {
  RayDifferential out;
  out.originScale = footprint;
  const float dn = dot(ray.direction, n);
  if (!(std::abs(dn) > 0)) return out;  // grazing: keep the footprint alone
  auto transfer = [&](Vec3f dOrigin, Vec3f dDirection, Vec3f* newOrigin, Vec3f* newDirection) {
    // The neighbour ray meets the tangent plane at t + dt (Igehy's transfer equation).
    const Vec3f offset = dOrigin + dDirection * t;
    const float dt = -dot(offset, n) / dn;
    *newOrigin = offset + ray.direction * dt;
    *newDirection = reflect(dDirection, n);
  };
  transfer(diff.dOriginX, diff.dDirectionX, &out.dOriginX, &out.dDirectionX);
  transfer(diff.dOriginY, diff.dDirectionY, &out.dOriginY, &out.dDirectionY);
  if (!isFinite(out.dOriginX) || !isFinite(out.dDirectionX) || !isFinite(out.dOriginY) || !isFinite(out.dDirectionY)) {
    RayDifferential footprintOnly;
    footprintOnly.originScale = footprint;
    return footprintOnly;
  }
  return out;
}

}  // namespace razor
