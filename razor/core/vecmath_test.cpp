#include "razor/core/vecmath.h"

#include <gtest/gtest.h>

#include <random>

#include <utility>
#include <vector>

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

// The inverse transpose of a transform's linear part by Gauss-Jordan elimination in double
// precision with partial pivoting: an oracle that shares no formula with Transform::normal.
struct Matrix3d {
  double a[3][3];
};

Matrix3d inverseTransposeOf(const Transform& t) {
  double m[3][6];
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 6; ++j) m[i][j] = j < 3 ? double(t.m[i][j]) : (j - 3 == i ? 1.0 : 0.0);
  for (int c = 0; c < 3; ++c) {
    int pivot = c;
    for (int r = c + 1; r < 3; ++r)
      if (std::abs(m[r][c]) > std::abs(m[pivot][c])) pivot = r;
    for (int j = 0; j < 6; ++j) std::swap(m[c][j], m[pivot][j]);
    const double p = m[c][c];
    for (int j = 0; j < 6; ++j) m[c][j] /= p;
    for (int r = 0; r < 3; ++r) {
      if (r == c) continue;
      const double f = m[r][c];
      for (int j = 0; j < 6; ++j) m[r][j] -= f * m[c][j];
    }
  }
  Matrix3d out;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) out.a[i][j] = m[j][i + 3];  // transposed
  return out;
}

double determinantOf(const Transform& t) {
  const auto& a = t.m;
  return double(a[0][0]) * (double(a[1][1]) * a[2][2] - double(a[1][2]) * a[2][1]) -
         double(a[0][1]) * (double(a[1][0]) * a[2][2] - double(a[1][2]) * a[2][0]) +
         double(a[0][2]) * (double(a[1][0]) * a[2][1] - double(a[1][1]) * a[2][0]);
}

// sign(det) * A^-T n, normalized in double: the direction Transform::normal must give.
Vec3f expectedNormal(const Transform& t, Vec3f n) {
  const Matrix3d it = inverseTransposeOf(t);
  const double s = determinantOf(t) < 0 ? -1 : 1;
  double r[3];
  for (int i = 0; i < 3; ++i) r[i] = s * (it.a[i][0] * n.x + it.a[i][1] * n.y + it.a[i][2] * n.z);
  const double len = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
  return {float(r[0] / len), float(r[1] / len), float(r[2] / len)};
}

Transform shear(float xy, float xz, float yz) {
  Transform t;
  t.m[0][1] = xy;
  t.m[0][2] = xz;
  t.m[1][2] = yz;
  return t;
}

// Rotations about arbitrary axes, shears, non-uniform scales, mirrors and their products.
std::vector<std::pair<const char*, Transform>> linearCases() {
  return {
      {"rotate 40 about y", Transform::rotate(40, {0, 1, 0})},
      {"rotate 73 about (1,2,3)", Transform::rotate(73, {1, 2, 3})},
      {"rotate -121 about (-0.3,0.9,0.2)", Transform::rotate(-121, {-0.3f, 0.9f, 0.2f})},
      {"shear xy", shear(0.8f, 0, 0)},
      {"shear xy xz yz", shear(0.5f, -1.2f, 0.7f)},
      {"scale (4,1,0.25)", Transform::scale({4, 1, 0.25f})},
      {"mirror x", Transform::scale({-1, 1, 1})},
      {"mirror xyz", Transform::scale({-2, -0.5f, -3})},
      {"rotate * shear * scale",
       Transform::rotate(33, {1, -1, 2}) * shear(0.3f, 0.4f, -0.6f) * Transform::scale({2, 0.5f, 1.5f})},
      {"mirror * rotate * shear",
       Transform::scale({1, -1, 1}) * Transform::rotate(57, {0.2f, 1, -0.4f}) * shear(-0.9f, 0, 0.35f)},
      {"translated rotation", Transform::translate({1e3f, -5, 7}) * Transform::rotate(200, {0, 0, 1})},
  };
}

TEST(VecMath, NormalsTransformByTheInverseTranspose) {
  SampleStream stream(17, 0, 3);
  uint32_t d = 0;
  for (const auto& [name, t] : linearCases())
    for (int k = 0; k < 50; ++k) {
      const Vec3f n = normalize(Vec3f(stream.uniform(d++) - 0.5f, stream.uniform(d++) - 0.5f, stream.uniform(d++) - 0.5f));
      const Vec3f got = normalize(t.normal(n)), want = expectedNormal(t, n);
      EXPECT_NEAR(got.x, want.x, 2e-5) << name;
      EXPECT_NEAR(got.y, want.y, 2e-5) << name;
      EXPECT_NEAR(got.z, want.z, 2e-5) << name;
    }
}

TEST(VecMath, TransformedNormalsStayPerpendicularToTransformedTangents) {
  for (const auto& [name, t] : linearCases()) {
    const Vec3f e1 = normalize(Vec3f(1, 0.3f, -0.2f)), e2 = normalize(Vec3f(-0.1f, 1, 0.5f));
    const Vec3f n = t.normal(cross(e1, e2));
    const Vec3f a = t.vector(e1), b = t.vector(e2);
    EXPECT_NEAR(dot(normalize(n), normalize(a)), 0, 1e-5) << name;
    EXPECT_NEAR(dot(normalize(n), normalize(b)), 0, 1e-5) << name;
  }
}

TEST(VecMath, TransformedNormalsAgreeWithTheWindingOfTransformedEdges) {
  // cross(A e1, A e2) = cofactor(A) cross(e1, e2): the geometric normal of a transformed
  // triangle, which a mirror flips, is the transformed normal, length and side included.
  for (const auto& [name, t] : linearCases()) {
    const Vec3f e1(0.7f, -0.2f, 0.4f), e2(0.1f, 0.9f, -0.3f);
    const Vec3f winding = cross(t.vector(e1), t.vector(e2));
    const Vec3f n = t.normal(cross(e1, e2));
    EXPECT_GT(dot(n, winding), 0) << name;
    EXPECT_NEAR(length(n - winding), 0, 1e-5f * length(winding)) << name;
  }
  // Mirrored in x, the face with edges y, z (normal x) gets edges y, z still: its winding
  // normal stays +x, where A^-T alone would give -x; a face with normal y (edges z, x) gets
  // edges z, -x and normal -y.
  const Transform mirror = Transform::scale({-1, 1, 1});
  EXPECT_EQ(mirror.normal({1, 0, 0}), Vec3f(1, 0, 0));
  EXPECT_EQ(mirror.normal({0, 1, 0}), Vec3f(0, -1, 0));
}

TEST(VecMath, AxisReachBoundsEveryUnitVector) {
  SampleStream stream(5, 1, 9);
  uint32_t d = 0;
  for (const auto& [name, t] : linearCases()) {
    const Vec3f reach = t.axisReach();
    for (int k = 0; k < 200; ++k) {
      const Vec3f v = normalize(Vec3f(stream.uniform(d++) - 0.5f, stream.uniform(d++) - 0.5f, stream.uniform(d++) - 0.5f));
      const Vec3f w = abs(t.vector(v));
      for (int a = 0; a < 3; ++a) EXPECT_LE(w[a], reach[a] * (1 + 1e-6f)) << name;
    }
  }
  // x' = x + y + z: unit columns, yet (1,1,1)/sqrt(3) reaches sqrt(3) along x.
  const Transform t = shear(1, 1, 0);
  EXPECT_NEAR(t.vector(normalize(Vec3f(1, 1, 1))).x, std::sqrt(3.f), 1e-5);
  EXPECT_NEAR(t.axisReach().x, std::sqrt(3.f), 1e-5);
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

// Packed normals come back within 1e-4 rad of the unit vector packed: over the sphere (both
// hemispheres, the equator where the map folds, the axes and the octahedron's edges), and the
// axes exactly.
TEST(PackedNormal, ComesBackWithin1e4RadiansEverywhere) {
  std::mt19937 rng(7);
  std::normal_distribution<float> g;
  std::vector<Vec3f> dirs;
  for (int i = 0; i < 200000; ++i) dirs.push_back(normalize(Vec3f(g(rng), g(rng), g(rng))));
  for (int i = 0; i < 2000; ++i) {
    const float a = float(i) * 0.00314159f;
    dirs.push_back(Vec3f(std::cos(a), std::sin(a), 0.f));             // the fold
    dirs.push_back(normalize(Vec3f(std::cos(a), 0.f, std::sin(a))));  // octahedron edges
    dirs.push_back(normalize(Vec3f(0.f, std::cos(a), -std::sin(a))));
  }
  double worst = 0;
  for (const Vec3f& n : dirs) {
    const Vec3f back = PackedNormal::pack(n).unpack();
    EXPECT_NEAR(length(back), 1.f, 1e-6f);
    // The angle in double (acos of a float dot product cannot resolve 1e-4 rad).
    const double c[3] = {double(back.y) * n.z - double(back.z) * n.y, double(back.z) * n.x - double(back.x) * n.z,
                         double(back.x) * n.y - double(back.y) * n.x};
    const double d = double(back.x) * n.x + double(back.y) * n.y + double(back.z) * n.z;
    worst = std::max(worst, std::atan2(std::sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]), d));
  }
  EXPECT_LT(worst, 1e-4);
  for (Vec3f axis : {Vec3f(1, 0, 0), Vec3f(-1, 0, 0), Vec3f(0, 1, 0), Vec3f(0, -1, 0), Vec3f(0, 0, 1), Vec3f(0, 0, -1)})
    EXPECT_EQ(PackedNormal::pack(axis).unpack(), axis);
}

}  // namespace razor
