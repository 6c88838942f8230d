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
  if (!(c.aperture >= 0) || !std::isfinite(c.aperture)) throw Error("camera aperture {} is not a radius >= 0", c.aperture);
  aperture_ = c.aperture;
  // The plane of focus, at focus_distance along the view axis (0: at the target).
  focus_ = c.focusDistance > 0 ? c.focusDistance : length(view);
}

void PinholeCamera::generate(float px, float py, float lensU, float lensV, Ray* ray, RayDifferential* diff) const {
  generate(px, py, ray, diff);
  if (aperture_ <= 0) return;
  // Concentric map of the square onto the unit disk (Shirley and Chiu 1997).
  const float a = 2 * lensU - 1, b = 2 * lensV - 1;
  float r = 0, phi = 0;
  if (a != 0 || b != 0) {
    if (std::abs(a) > std::abs(b)) r = a, phi = (kPi / 4) * (b / a);
    else r = b, phi = kPi / 2 - (kPi / 4) * (a / b);
  }
  const Vec3f lens = (right_ * std::cos(phi) + up_ * std::sin(phi)) * (r * aperture_);
  // The pinhole ray's direction has unit component along the view axis, so it reaches the
  // plane of focus at t = focus_; the lens ray goes there too, and keeps that unit component.
  const Vec3f focusPoint = ray->direction * focus_;
  ray->origin = eye_ + lens;
  ray->direction = (focusPoint - lens) / focus_;
  // Neighbour rays through the same lens point: their focus points move by the pinhole
  // differentials times focus_, so the direction differentials are unchanged and the origins
  // equal.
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
