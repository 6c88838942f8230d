#include "razor/render/camera.h"

#include <gtest/gtest.h>

namespace razor {

// The differentials must predict the neighbouring pixel's ray: compare them with finite
// differences of rays one pixel apart, and the scale with the distance between the rays.
TEST(RayDifferentials, MatchFiniteDifferencesOfNeighbouringPixels) {
  Camera c;
  c.eye = {1, 2, 3};
  c.target = {-2, 0.5f, -4};
  c.up = {0, 1, 0};
  c.fovYDegrees = 50;
  PinholeCamera camera(c, 640, 480);
  for (float px : {0.5f, 100.25f, 320.f, 639.5f})
    for (float py : {0.5f, 240.f, 479.5f}) {
      Ray r, rx, ry;
      RayDifferential d, dx, dy;
      camera.generate(px, py, &r, &d);
      camera.generate(px + 1, py, &rx, &dx);
      camera.generate(px, py + 1, &ry, &dy);
      Vec3f fdx = rx.direction - r.direction, fdy = ry.direction - r.direction;
      EXPECT_NEAR(distance(fdx, d.dDirectionX), 0, 1e-5);
      EXPECT_NEAR(distance(fdy, d.dDirectionY), 0, 1e-5);
      EXPECT_NEAR(distance(rx.origin - r.origin, d.dOriginX), 0, 1e-6);
      // Scale at t: the smaller perpendicular distance to the neighbour rays.
      BeamWidth scale(r, d);
      for (float t : {0.5f, 3.f, 40.f}) {
        Vec3f u = normalize(r.direction);
        auto perpDistance = [&](const Ray& n) {
          Vec3f off = n.at(t) - r.at(t);
          return length(off - u * dot(off, u));
        };
        const float expected = std::min(perpDistance(rx), perpDistance(ry));
        EXPECT_NEAR(scale.at(t), expected, 1e-4f * std::max(1.f, expected));
      }
      EXPECT_EQ(scale.at(0), 0.f);  // a pinhole: the beam starts as a point
    }
}

TEST(RayDifferentials, ScaleNeverFallsBelowTheOriginScale) {
  Ray r{{0, 0, 0}, {0, 0, 1}};
  RayDifferential d;
  d.dDirectionX = {0.01f, 0, 0};
  d.dDirectionY = {0, 0.02f, 0};
  d.originScale = 0.5f;
  BeamWidth s(r, d);
  EXPECT_FLOAT_EQ(s.at(1), 0.5f);
  EXPECT_FLOAT_EQ(s.at(100), 1.f);  // min(1, 2) once the beam outgrows the origin's footprint
}

TEST(PinholeCamera, PixelWidthGrowsLinearlyWithDepth) {
  Camera c;
  c.fovYDegrees = 90;
  PinholeCamera camera(c, 100, 100);
  EXPECT_NEAR(camera.pixelWidthAt(1), 2.f / 100, 1e-6);
  EXPECT_NEAR(camera.pixelWidthAt(10), 20.f / 100, 1e-5);
}

}  // namespace razor
