#include "razor/shade/secondary_rays.h"

#include <gtest/gtest.h>

#include <cmath>

namespace razor {

namespace {

// The point where the neighbour ray (origin + dOrigin, direction + dDirection) is at parameter t.
Vec3f neighbourAt(const Ray& ray, Vec3f dOrigin, Vec3f dDirection, float t) {
  return ray.origin + dOrigin + (ray.direction + dDirection) * t;
}

}  // namespace

TEST(SecondaryRays, AreaLightRaysStartAtTheFootprintAndEndAtTheSampleSpacing) {
  // A shadow ray 10 units straight up to a light whose strata are 0.5 x 0.25 apart.
  Ray ray;
  ray.origin = {0, 0, 0};
  ray.direction = {0, 0, 10};
  const RayDifferential d = areaLightDifferential(0.01f, {0.5f, 0, 0}, {0, 0.25f, 0});
  const BeamWidth scale(ray, d);
  EXPECT_FLOAT_EQ(scale.at(0), 0.01f);     // leaving the surface: its footprint
  EXPECT_FLOAT_EQ(scale.at(1), 0.25f);     // at the light: the smaller sample spacing
  EXPECT_NEAR(scale.at(0.5f), 0.125f, 1e-6f);  // the pair takes over, linearly
  EXPECT_GE(scale.at(0.01f), 0.01f);       // never below the origin's scale
}

TEST(SecondaryRays, HemisphereRaysWidenByTheAngularSpacingOfTheSamples) {
  Ray ray;
  ray.direction = normalize(Vec3f(1, 2, 3)) * 2.f;  // any length: the spacing is per unit t
  const int count = 16;
  const RayDifferential d = hemisphereDifferential(0.001f, ray.direction, count);
  const BeamWidth scale(ray, d);
  const float angle = std::sqrt(2 * kPi / count);
  // At distance D = 2t from the origin the beam is about D * angle wide.
  EXPECT_NEAR(scale.at(5), 10 * angle, 1e-4f);
  EXPECT_FLOAT_EQ(scale.at(0), 0.001f);
}

TEST(SecondaryRays, AFlatMirrorKeepsTheBeamAsFiniteDifferencesOfReflectedRaysDo) {
  // A beam from (0, 0, 5) hits the plane z = 0 obliquely and reflects; its differentials must
  // predict where the reflected neighbour ray is, as reflecting the neighbour ray itself does.
  Ray ray;
  ray.origin = {0, 0, 5};
  ray.direction = {1, 0.5f, -1};
  RayDifferential d;
  d.dDirectionX = {0.002f, 0, 0};
  d.dDirectionY = {0, 0.003f, 0.001f};
  const Vec3f n(0, 0, 1);
  const float t = 5;  // z = 5 - 5 = 0
  const RayDifferential r = reflectedDifferential(ray, d, t, n, 0.004f);
  Ray reflected;
  reflected.origin = ray.at(t);
  reflected.direction = reflect(ray.direction, n);
  EXPECT_FLOAT_EQ(length(reflected.direction), length(ray.direction));
  EXPECT_FLOAT_EQ(r.originScale, 0.004f);
  for (int axis = 0; axis < 2; ++axis) {
    const Vec3f dO = axis == 0 ? d.dOriginX : d.dOriginY, dD = axis == 0 ? d.dDirectionX : d.dDirectionY;
    // The neighbour ray, traced and reflected exactly.
    Ray neighbour;
    neighbour.origin = ray.origin + dO;
    neighbour.direction = ray.direction + dD;
    const float tn = -neighbour.origin.z / neighbour.direction.z;
    const Vec3f hitN = neighbour.at(tn);
    const Vec3f dirN = reflect(neighbour.direction, n);
    const Vec3f rO = axis == 0 ? r.dOriginX : r.dOriginY, rD = axis == 0 ? r.dDirectionX : r.dDirectionY;
    // Differentials are first order: the prediction may be off by a second-order term, 1% of
    // the neighbour's offset here.
    EXPECT_LT(length(reflected.origin + rO - hitN), 0.01f * length(rO)) << "axis " << axis;
    // Far along, the predicted neighbour lies on the exact reflected neighbour ray (a flat
    // mirror), again up to the second-order term.
    const Vec3f predicted = neighbourAt(reflected, rO, rD, 20);
    const Vec3f toPredicted = predicted - hitN;
    const Vec3f along = normalize(dirN);
    const Vec3f off = toPredicted - along * dot(toPredicted, along);
    EXPECT_LT(length(off), 0.01f * length(rO + rD * 20)) << "axis " << axis;
  }
}

TEST(SecondaryRays, GrazingAndNonFiniteInputsKeepTheFootprintAlone) {
  Ray ray;
  ray.origin = {0, 0, 0};
  ray.direction = {1, 0, 0};  // in the plane of the normal's surface: grazing
  RayDifferential d;
  d.dDirectionX = {0, 0.01f, 0};
  const RayDifferential r = reflectedDifferential(ray, d, 1, {0, 0, 1}, 0.5f);
  EXPECT_EQ(r.originScale, 0.5f);
  EXPECT_EQ(length(r.dDirectionX), 0.f);
  d.dDirectionX = {0, NAN, 0};
  ray.direction = {1, 0, -1};
  const RayDifferential nan = reflectedDifferential(ray, d, 1, {0, 0, 1}, 0.5f);
  EXPECT_TRUE(isFinite(nan.dOriginX) && isFinite(nan.dDirectionX));
  EXPECT_EQ(nan.originScale, 0.5f);
}

}  // namespace razor
