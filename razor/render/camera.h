// The pinhole camera and its ray differentials: the neighbour rays one pixel right and one
// pixel down (Igehy 1999). Directions are not normalized, so a ray and its neighbours are
// linear in the film position and the differentials are exact.
#pragma once

#include "razor/core/ray.h"
#include "razor/scene/scene.h"

namespace razor {

class PinholeCamera {
 public:
  PinholeCamera(const Camera& camera, int width, int height);

  // The ray through continuous film position (px, py) in pixels, (0, 0) the top-left corner.
  void generate(float px, float py, Ray* ray, RayDifferential* diff) const;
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
};

}  // namespace razor
