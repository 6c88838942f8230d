#include "razor/core/vecmath.h"

namespace razor {

Vec3f Transform::normal(Vec3f n) const {
  // The cofactor matrix C of the linear part A is det(A) * A^-T; row i of C dotted with n is
  // component i of C n. (Summing the rows weighted by n's components instead gives C^T n =
  // adj(A) n = det(A) * A^-1 n: right only for symmetric A, so rotations turned normals the
  // opposite way.) The det factor is kept on purpose: a mirror (det < 0) flips the normal the
  // way it flips the cross product of transformed edges, cross(A e1, A e2) = C cross(e1, e2),
  // so a normal stays on the side the mesh's winding gives its geometric normal. Callers
  // normalize; a singular A gives the zero vector.
  const auto& a = m;
  const Vec3f c0{a[1][1] * a[2][2] - a[1][2] * a[2][1], a[1][2] * a[2][0] - a[1][0] * a[2][2],
                 a[1][0] * a[2][1] - a[1][1] * a[2][0]};
  const Vec3f c1{a[0][2] * a[2][1] - a[0][1] * a[2][2], a[0][0] * a[2][2] - a[0][2] * a[2][0],
                 a[0][1] * a[2][0] - a[0][0] * a[2][1]};
  const Vec3f c2{a[0][1] * a[1][2] - a[0][2] * a[1][1], a[0][2] * a[1][0] - a[0][0] * a[1][2],
                 a[0][0] * a[1][1] - a[0][1] * a[1][0]};
  return {dot(c0, n), dot(c1, n), dot(c2, n)};
}

Vec3f Transform::axisReach() const {
  // Component k of A v is dot(row k, v), at most |row k| for a unit v (Cauchy-Schwarz). The
  // largest column length, used before, falls short under shear: x' = x + y + z has unit
  // columns but moves a unit vector up to sqrt(3) along x.
  Vec3f r;
  for (int k = 0; k < 3; ++k) r[k] = length(Vec3f(m[k][0], m[k][1], m[k][2]));
  return r;
}

Bounds3f Transform::bounds(const Bounds3f& b) const {
  Bounds3f r;
  if (b.empty()) return r;
  for (int i = 0; i < 8; ++i) {
    Vec3f p{(i & 1) ? b.upper.x : b.lower.x, (i & 2) ? b.upper.y : b.lower.y,
            (i & 4) ? b.upper.z : b.lower.z};
    r.extend(point(p));
  }
  return r.conservative();
}

bool Transform::isIdentity() const {
  Transform id;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 4; ++j)
      if (m[i][j] != id.m[i][j]) return false;
  return true;
}

Transform Transform::lerp(float t, const Transform& a, const Transform& b) {
  Transform r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 4; ++j) r.m[i][j] = (1 - t) * a.m[i][j] + t * b.m[i][j];
  return r;
}

}  // namespace razor
