#include "razor/core/vecmath.h"

namespace razor {

Vec3f Transform::normal(Vec3f n) const {
  // Cofactor matrix of the linear part = det * inverse transpose; the scale drops out when the
  // caller normalizes.
  const auto& a = m;
  Vec3f c0{a[1][1] * a[2][2] - a[1][2] * a[2][1], a[1][2] * a[2][0] - a[1][0] * a[2][2],
           a[1][0] * a[2][1] - a[1][1] * a[2][0]};
  Vec3f c1{a[0][2] * a[2][1] - a[0][1] * a[2][2], a[0][0] * a[2][2] - a[0][2] * a[2][0],
           a[0][1] * a[2][0] - a[0][0] * a[2][1]};
  Vec3f c2{a[0][1] * a[1][2] - a[0][2] * a[1][1], a[0][2] * a[1][0] - a[0][0] * a[1][2],
           a[0][0] * a[1][1] - a[0][1] * a[1][0]};
  return c0 * n.x + c1 * n.y + c2 * n.z;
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
