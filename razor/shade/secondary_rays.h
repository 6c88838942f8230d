// Differentials of the rays a hit spawns (paper 4.1.1): each keeps the scale of the point it
// leaves (RayDifferential::originScale, the footprint the arriving ray had there) plus the one
// differential pair that matters most for it, so its level of detail starts at the surface's
// and grows coarser as its beam widens. A ray without a pair keeps the origin's scale.
#pragma once

#include "razor/core/ray.h"

namespace razor {

// A shadow ray towards a sample of an area light, direction = (sample - origin): the pair is
// the neighbouring samples, `stepX` and `stepY` apart on the light (its edges divided by the
// strata per side), so the beam is the origin's footprint at first and the sample spacing at the
// light.
RayDifferential areaLightDifferential(float footprint, Vec3f stepX, Vec3f stepY);

// One of `rays` hemisphere directions (ambient occlusion): the pair is the angular spacing of the
// samples, sqrt(2 pi / rays) radians, about `direction`.
RayDifferential hemisphereDifferential(float footprint, Vec3f direction, int rays);

// Mirror reflection at a hit at parameter t of `ray` (Igehy 1999, with the surface taken as
// locally flat): the arriving differentials transferred onto the tangent plane of normal n and
// reflected, so a flat mirror keeps the beam's divergence.
RayDifferential reflectedDifferential(const Ray& ray, const RayDifferential& diff, float t, Vec3f n,
                                      float footprint);

// The reflection of direction d about the unit normal n: same length as d, so a beam's
// differentials stay linear in t.
inline Vec3f reflect(Vec3f d, Vec3f n) { return d - n * (2 * dot(d, n)); }

}  // namespace razor
