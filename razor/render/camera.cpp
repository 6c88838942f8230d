#include "razor/render/camera.h"

#include <cmath>

#include "razor/core/error.h"

namespace razor {

PinholeCamera::PinholeCamera(const Camera& c, int width, int height)
    : width_(float(width)), height_(float(height)) {
  if (!(c.fovYDegrees > 0 && c.fovYDegrees < 180)) throw Error("camera fov {} is outside (0, 180)", c.fovYDegrees);
  Vec3f view = c.target - c.eye;
  if (!(length(view) > 0) || !isFinite(view)) throw Error("camera eye and target coincide or are not finite");
  eye_ = c.eye;
  forward_ = normalize(view);
  Vec3f r = cross(forward_, c.up);
  if (!(length(r) > 1e-6f)) r = cross(forward_, std::abs(forward_.y) < 0.9f ? Vec3f(0, 1, 0) : Vec3f(1, 0, 0));
  right_ = normalize(r);
  up_ = cross(right_, forward_);
  tanHalfY_ = std::tan(c.fovYDegrees * kPi / 360);
  tanHalfX_ = tanHalfY_ * width_ / height_;
  pixelAngle_ = 2 * tanHalfY_ / height_;
}

void PinholeCamera::generate(float px, float py, Ray* ray, RayDifferential* diff) const {
  const float sx = (2 * px / width_ - 1) * tanHalfX_;
  const float sy = (1 - 2 * py / height_) * tanHalfY_;
  ray->origin = eye_;
  ray->direction = forward_ + right_ * sx + up_ * sy;
  ray->tMin = 0;
  ray->tMax = kInfinity;
  diff->dOriginX = Vec3f(0.f);
  diff->dOriginY = Vec3f(0.f);
  diff->dDirectionX = right_ * (2 * tanHalfX_ / width_);
  diff->dDirectionY = up_ * (-2 * tanHalfY_ / height_);
  diff->originScale = 0;
}

float PinholeCamera::pixelWidthNear(const Bounds3f& region) const {
  // Distance from the eye to the box (zero inside it); the depth is at most that distance.
  Vec3f nearest = min(max(eye_, region.lower), region.upper);
  return pixelWidthAt(distance(eye_, nearest));
}

}  // namespace razor
