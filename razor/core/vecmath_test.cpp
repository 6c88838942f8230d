#include "razor/core/vecmath.h"

#include <gtest/gtest.h>

#include "razor/core/rng.h"

namespace razor {

TEST(VecMath, CrossAndDot) {
  Vec3f x(1, 0, 0), y(0, 1, 0);
  EXPECT_EQ(cross(x, y), Vec3f(0, 0, 1));
  EXPECT_EQ(dot(x, y), 0.f);
  EXPECT_FLOAT_EQ(length(Vec3f(3, 4, 0)), 5.f);
}

TEST(VecMath, CoordinateSystemIsOrthonormal) {
  for (Vec3f n : {Vec3f(0, 0, 1), Vec3f(0, 0, -1), normalize(Vec3f(1, 2, 3)), normalize(Vec3f(-1, 0.001f, 0))}) {
    Vec3f s, t;
    coordinateSystem(n, &s, &t);
    EXPECT_NEAR(dot(s, t), 0, 1e-6);
    EXPECT_NEAR(dot(s, n), 0, 1e-6);
    EXPECT_NEAR(length(s), 1, 1e-6);
    EXPECT_NEAR(length(t), 1, 1e-6);
  }
}

TEST(VecMath, TransformComposesAndTransformsNormals) {
  Transform t = Transform::translate({1, 2, 3}) * Transform::rotate(90, {0, 0, 1}) * Transform::scale({2, 1, 1});
  Vec3f p = t.point({1, 0, 0});  // scale -> (2,0,0), rotate -> (0,2,0), translate -> (1,4,3)
  EXPECT_NEAR(p.x, 1, 1e-5);
  EXPECT_NEAR(p.y, 4, 1e-5);
  EXPECT_NEAR(p.z, 3, 1e-5);
  // A normal stays perpendicular to a transformed tangent under non-uniform scale.
  Transform s = Transform::scale({4, 1, 1});
  Vec3f tangent = s.vector(normalize(Vec3f(1, -1, 0)));
  Vec3f normal = s.normal(normalize(Vec3f(1, 1, 0)));
  EXPECT_NEAR(dot(tangent, normal), 0, 1e-5);
}

TEST(VecMath, TransformedBoundsContainTransformedCorners) {
  Transform t = Transform::rotate(33, {1, 1, 0}) * Transform::translate({1e5f, 0, 0});
  Bounds3f b({-1, -2, -3}, {1, 2, 3});
  Bounds3f tb = t.bounds(b);
  for (int i = 0; i < 8; ++i) {
    Vec3f c{(i & 1) ? 1.f : -1.f, (i & 2) ? 2.f : -2.f, (i & 4) ? 3.f : -3.f};
    EXPECT_TRUE(tb.contains(t.point(c)));
  }
}

TEST(VecMath, NextFloatMovesOneUlp) {
  EXPECT_GT(nextFloatUp(1.f), 1.f);
  EXPECT_LT(nextFloatDown(1.f), 1.f);
  EXPECT_GT(nextFloatUp(-0.f), 0.f);
  EXPECT_EQ(nextFloatDown(nextFloatUp(3.5f)), 3.5f);
}

TEST(SampleStream, IsAPureFunctionOfItsKey) {
  SampleStream a(7, 3, 11), b(7, 3, 11), c(8, 3, 11);
  for (uint32_t d = 0; d < 100; ++d) {
    EXPECT_EQ(a.uniform(d), b.uniform(d));
    EXPECT_GE(a.uniform(d), 0.f);
    EXPECT_LT(a.uniform(d), 1.f);
  }
  int differ = 0;
  for (uint32_t d = 0; d < 100; ++d) differ += a.uniform(d) != c.uniform(d);
  EXPECT_GT(differ, 95);
}

TEST(SampleStream, IsUniformEnough) {
  // A chi-square check over 16 bins: a broken mix would pile numbers up.
  int bins[16] = {};
  const int n = 160000;
  for (int i = 0; i < n; ++i) bins[int(SampleStream(uint32_t(i), 0, 5).uniform(0) * 16)]++;
  double chi2 = 0;
  for (int b : bins) chi2 += (b - n / 16.0) * (b - n / 16.0) / (n / 16.0);
  EXPECT_LT(chi2, 37.7);  // p = 0.001 for 15 degrees of freedom
}

TEST(VecMath, FastLog2IsCloseMonotoneAndExactAtPowersOfTwo) {
  for (int e = -126; e <= 127; ++e) EXPECT_EQ(fastLog2(std::ldexp(1.f, e)), float(e)) << e;
  float previous = -kInfinity;
  double worst = 0;
  for (float x = 0.01f; x < 100; x *= 1.0001f) {
    const float y = fastLog2(x);
    worst = std::max(worst, std::abs(double(y) - std::log2(double(x))));
    EXPECT_GE(y, previous) << x;  // monotone: a blend weight never runs backwards
    previous = y;
  }
  EXPECT_LT(worst, 1e-5);
  EXPECT_TRUE(std::isnan(fastLog2(-1.f)));
  EXPECT_TRUE(std::isnan(fastLog2(std::numeric_limits<float>::quiet_NaN())));
  EXPECT_EQ(fastLog2(0.f), -kInfinity);
  EXPECT_EQ(fastLog2(kInfinity), kInfinity);
  EXPECT_NEAR(fastLog2(1e-40f), std::log2(1e-40), 1e-4);  // denormal: the exact log2
}

}  // namespace razor
