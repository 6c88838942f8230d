// The pinhole camera and its ray differentials: the neighbour rays one pixel right and one
// pixel down (Igehy 1999). Directions are not normalized, so a ray and its neighbours are
// linear in the film position and the differentials are exact. With an aperture (Camera::
// aperture > 0, the depth_of_field effect) it is a thin lens: rays start on a disk of that
// radius and meet the pinhole ray on the plane of focus; the neighbours keep the same lens
// point, so they too are exact.
#pragma once

#include "razor/core/ray.h"
#include "razor/scene/scene.h"

namespace razor {

class PinholeCamera {
 public:
  PinholeCamera(const Camera& camera, int width, int height);

  // The ray through continuous film position (px, py) in pixels, (0, 0) the top-left corner.
  void generate(float px, float py, Ray* ray, RayDifferential* diff) const;
  // The thin-lens ray through (px, py) from lens sample (lensU, lensV) in [0, 1)^2 (a pinhole
  // ray when the aperture is 0).
  void generate(float px, float py, float lensU, float lensV, Ray* ray, RayDifferential* diff) const;
  float aperture() const { return aperture_; }
  float focusDistance() const { return focus_; }
  // The world-space width of one pixel at `depth` along the view axis.
  float pixelWidthAt(float depth) const { return depth * pixelAngle_; }
  // The world-space width of one pixel at the point nearest the eye within `region`.
  float pixelWidthNear(const Bounds3f& region) const;
  Vec3f eye() const { return eye_; }
  Vec3f forward() const { return forward_; }

 private:
  Vec3f eye_, forward_, right_, up_;
  float tanHalfX_, tanHalfY_;
  float width_, height_;
  float pixelAngle_;  // world width of a pixel per unit of depth
  float aperture_ = 0, focus_ = 1;  // lens radius; depth of the plane of focus
};

}  // namespace razor
